"""The maneuvers on the platform: launched vehicle processes (and a traffic process for the
cut-in) join at the tail and in the middle, leave from the middle, and let a cut-in pass.

Each launch runs the paper's platoon at 5 m/s (tests/runtime/mruntime_cases.py) at
``time_scale = 2`` until the leader's DONE of every maneuver arrives over the bus, plus
:data:`SETTLE` s, within the config's 40 s of platform time (polled, never timed), then
stops with SIGTERM. The bags then hold the coordination (every message of the protocol,
DONE included), the lanes (truth, beacons) and the phases (status); no two vehicles of one
lane ever overlap (each truth's lane-aware gap stays positive), and the gaps settle.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mruntime_cases import (
    CUT_IN,
    DURATION,
    JOIN_MIDDLE,
    JOIN_TAIL,
    LEAVE_MIDDLE,
    SPEED,
    TOLERANCE,
    write,
)

from platoonlab.io import bags
from platoonlab.maneuver.protocol import Code
from platoonlab.runtime import keys
from platoonlab.runtime.bus import Received
from platoonlab.runtime.launch import Platform

pytestmark = [pytest.mark.process, pytest.mark.slow]

PID = "mplatoon"
SETTLE = 6.0
"""[s, platform time] the run goes on after the last DONE, for the gaps to settle."""
DESIRED = 0.78 * SPEED + 0.6  # [m] the desired gap at the cruise speed (length 0)
SETTLED = 2 * TOLERANCE
"""[m] the median distance of the gaps from their desired value over the last
:data:`SETTLE` s: the maneuvers end within their tolerance (the agents check it), and on
this shared machine (load 5.5 on 2 cores measured) process stalls of up to seconds shake
the platoon by tenths of a metre more (tests/runtime/test_platform.py measures them);
final samples 0.8-0.9 m off were seen under that load."""


@dataclass
class Watch:
    """The maneuver messages the launcher's bus receives."""

    done: set[int] = field(default_factory=set)
    t_done: float = 0.0
    codes: list[tuple[int, str, int]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def __call__(self, rec: Received) -> None:
        m = rec.msg
        with self.lock:
            self.codes.append((int(m.maneuver), Code(int(m.code)).name, int(m.sender)))
            if int(m.code) == Code.DONE:
                self.done.add(int(m.maneuver))
                self.t_done = max(self.t_done, float(m.t))


@dataclass(frozen=True)
class Run:
    """A finished launch: its bag folder and what the launcher saw."""

    bag: Path
    watch: Watch
    returncodes: tuple[int | None, ...]
    traffic: tuple[int | None, ...]


def launch(tmp: Path, maneuvers: list[dict[str, Any]]) -> Run:
    """Launch ``maneuvers``; stop :data:`SETTLE` s after the last DONE (or at the end)."""
    path = write(tmp, maneuvers)
    watch = Watch()
    with Platform(path, bag=tmp / "bag") as platform:
        platform.bus.subscribe(keys.vehicles(PID, "maneuver"), watch)
        platform.start()
        t = 0.0
        while t < DURATION:
            t += 0.5
            platform.wait(duration=t)  # platform time since START
            with watch.lock:
                if len(watch.done) == len(maneuvers) and t >= watch.t_done + SETTLE:
                    break
        result = platform.stop()
    return Run(tmp / "bag", watch, result.returncodes, result.traffic)


def messages(root: Path, suffix: str) -> Iterator[tuple[str, Any]]:
    """Every recorded message on a topic ending in ``suffix`` of every recording."""
    for rec in bags.recordings(root).values():
        for m in bags.read(rec):
            if m.topic.endswith(suffix):
                yield m.topic, m.decode()


def truths(root: Path) -> dict[str, list[Any]]:
    """Each process's own truth (vehicle<i>: vehicle/<i>/truth; traffic from the GCS's)."""
    out: dict[str, list[Any]] = {}
    for name, rec in bags.recordings(root).items():
        for m in bags.read(rec):
            if not m.topic.endswith("/truth"):
                continue
            who, _, _ = m.topic.removeprefix(f"/platoon/{PID}/").rpartition("/")
            if (name == "gcs" and who.startswith("traffic")) or (
                name != "gcs" and who == f"vehicle/{name.removeprefix('vehicle')}"
            ):
                out.setdefault(who, []).append(m.decode())
    return out


def check_common(run: Run, maneuvers: list[dict[str, Any]]) -> dict[str, list[Any]]:
    """Clean exits; DONE of every maneuver in every vehicle's bag; no overlap in a lane;
    the gaps settled at the end. Returns the truths."""
    assert all(rc == 0 for rc in run.returncodes), run.returncodes
    assert all(rc == 0 for rc in run.traffic), run.traffic
    assert run.watch.done == set(range(len(maneuvers))), run.watch.codes
    for name, rec in bags.recordings(run.bag).items():
        done = {
            int(m.decode().maneuver)
            for m in bags.read(rec)
            if m.topic.endswith("/maneuver") and int(m.decode().code) == Code.DONE
        }
        assert done == set(range(len(maneuvers))), name
    seen = truths(run.bag)
    for i in range(1, 4):
        rows = seen[f"vehicle/{i}"]
        # a lane's gap (rear of the body ahead to the own front) never closes
        lane0 = [m.gap for m in rows if m.lane == 0 and math.isfinite(m.gap)]
        assert lane0, i
        assert min(lane0) > 0.0, (i, min(lane0))
    return seen


def final_gap(rows: list[Any]) -> float:
    """The median gap [m] over the run's last :data:`SETTLE` s."""
    end = rows[-1].t
    return float(np.median([m.gap for m in rows if m.t >= end - SETTLE]))


def phases(root: Path, i: int) -> list[str]:
    """Vehicle ``i``'s phases in its status, in order, repeats dropped."""
    out: list[str] = []
    for _, m in messages(root / f"vehicle{i}", f"vehicle/{i}/status"):
        if not out or out[-1] != m.phase:
            out.append(str(m.phase))
    return out


@pytest.mark.parametrize(
    ("maneuver", "slot"), [(JOIN_MIDDLE, 2), (JOIN_TAIL, 3)], ids=["middle", "tail"]
)
def test_a_launched_join_completes(tmp_path: Path, maneuver: dict[str, Any], slot: int) -> None:
    run = launch(tmp_path, [maneuver])
    seen = check_common(run, [maneuver])
    codes = [c for _, c, _ in run.watch.codes]
    expected = ["JOIN_REQUEST", "JOIN_ACCEPT", "IN_POSITION", "MERGE", "MERGED", "DONE"]
    if slot < 3:
        expected.insert(2, "GAP_OPEN")  # the rear vehicle opened the gap
    assert sorted(codes, key=expected.index) == expected == [c for c in codes if c in expected]
    lanes = [m.lane for m in seen[f"vehicle/{slot}"]]
    assert lanes[0] == 1
    assert lanes[-1] == 0
    assert lanes.count(1) > 10
    assert lanes == sorted(lanes, reverse=True)  # one lane change
    beacons = [m.lane for _, m in messages(tmp_path / "bag" / "gcs", f"vehicle/{slot}/state")]
    assert beacons[0] == 1
    assert beacons[-1] == 0
    assert {"approach", "merging", "platoon"} <= set(phases(tmp_path / "bag", slot))
    for i in range(1, 4):
        assert abs(final_gap(seen[f"vehicle/{i}"]) - DESIRED) < SETTLED, i


def test_a_launched_leave_completes(tmp_path: Path) -> None:
    run = launch(tmp_path, [LEAVE_MIDDLE])
    seen = check_common(run, [LEAVE_MIDDLE])
    codes = [c for _, c, _ in run.watch.codes]
    assert codes == ["LEAVE_REQUEST", "LEAVE_ACCEPT", "LEFT", "GAP_CLOSED", "DONE"]
    lanes = [m.lane for m in seen["vehicle/2"]]
    assert lanes[0] == 0
    assert lanes[-1] == 1
    assert lanes == sorted(lanes)
    assert "leaving" in phases(tmp_path / "bag", 2)
    # vehicle 3 closed the gap: it now follows vehicle 1 at one desired gap
    assert abs(final_gap(seen["vehicle/3"]) - DESIRED) < SETTLED
    assert abs(final_gap(seen["vehicle/1"]) - DESIRED) < SETTLED


def test_a_launched_cut_in_passes(tmp_path: Path) -> None:
    run = launch(tmp_path, [CUT_IN])
    seen = check_common(run, [CUT_IN])
    codes = [c for _, c, _ in run.watch.codes]
    assert codes[0] == "CUT_IN_DETECTED"
    assert codes[-1] == "DONE"
    assert {"CUT_OUT_DETECTED", "GAP_CLOSED"} <= set(codes)
    intruder = seen["traffic/0"]
    lanes = [m.lane for m in intruder]
    assert lanes[0] == 1
    assert 0 in lanes
    assert lanes[-1] == 1
    # nor did it touch the vehicle it cut in behind (length 0): at vehicle 1's truth times
    ahead = seen["vehicle/1"]
    for m in intruder:
        if m.lane == 0:
            near = min(ahead, key=lambda a: abs(a.t - m.t))
            assert near.p + near.v * (m.t - near.t) - m.p > 0.0, m.t
    # the follower's radar saw the intruder: a range well below its gap while it was in
    f = seen["vehicle/2"]
    assert min(m.gap for m in f if math.isfinite(m.gap)) < DESIRED / 2
    assert abs(final_gap(f) - DESIRED) < SETTLED
    assert {"cut_in", "cut_out"} <= set(phases(tmp_path / "bag", 2))
