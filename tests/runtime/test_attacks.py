"""Issue 13's attacks on a running platoon (real processes over Zenoh on loopback).

One launch of the paper's platoon (``time_scale = 3``); once every follower runs CACC the
test process attacks it, each attack as issue 13 found it on the old code:

- a flood of forged 1 MB messages (about 20 MB/s for 2 s, from a session without the key):
  dropped before any MAC, and the followers stay in CACC throughout;
- signed (GCS key) SET_GAINS of ``{"ka": Infinity}``, ``{"kp": 1e300}``, ``{"kp": NaN}``
  and an internally unstable set: refused on the vehicle, with the reason;
- vehicle 2's key posing as the GCS (an e-stop) and as vehicle 1 (a beacon): forged;
- beacons signed with vehicle 2's own key holding NaN t/p/v and 1e308: dropped, counted;
- one beacon of vehicle 2 with seq 2^64 - 1: the real beacons still arrive afterwards.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from platoonlab.io import bags, msgs
from platoonlab.runtime import keys
from platoonlab.runtime.auth import attachment, new_boot
from platoonlab.runtime.bus import Bus, Received
from platoonlab.runtime.clock import wall_ns
from platoonlab.runtime.launch import LaunchResult, Platform

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"
PID = "platoon"
SET_GAINS = msgs.constant("GcsCommand", "SET_GAINS")
ESTOP = msgs.constant("GcsCommand", "ESTOP")
CACC = msgs.constant("VehicleState", "MODE_CACC")
BAD_GAINS = ('{"ka": Infinity}', '{"kp": 1e300}', '{"kp": NaN}', '{"kp": 0.9, "kv": 0, "ka": 0}')
FLOOD = (1 << 20, 40, 0.05)  # 1 MB messages, 40 of them, one per 50 ms: 20 MB/s for 2 s

pytestmark = [pytest.mark.slow]


def config(tmp: Path) -> Path:
    text = PAPER.read_text(encoding="utf-8")
    text = text.replace('kind = "linear"', 'kind = "linear"\nrate = 10.0')
    text = text.replace("[comms]", "[comms]\nrate = 10.0")
    text += '\n[runtime]\ntime_scale = 3.0\nkey = "platoon-secret-in-the-config-0123"\n'
    path = tmp / "platoon.toml"
    path.write_text(text, encoding="utf-8")
    return path


def poll(what: Callable[[], bool], timeout: float = 30.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if what():
            return True
        time.sleep(0.05)
    return False


@dataclass
class Attacked:
    bag: Path
    result: LaunchResult
    status: dict[int, Any]
    notes: dict[str, Any]


def beacon(template: Any, **fields: Any) -> bytes:
    values = {k: getattr(template, k) for k in template.__dataclass_fields__}
    values.update(fields)
    return msgs.encode(msgs.make("VehicleState", **values))


@pytest.fixture(scope="module")
def attacked(tmp_path_factory: pytest.TempPathFactory) -> Attacked:
    tmp = tmp_path_factory.mktemp("attacks")
    bag = tmp / "bag"
    status: dict[int, Any] = {}
    notes: dict[str, Any] = {}
    with Platform(config(tmp), bag=bag) as platform:
        bus = platform.bus
        captured: list[Received] = []
        state1, state2 = keys.vehicle(PID, 1, "state"), keys.vehicle(PID, 2, "state")
        bus.subscribe(state2, captured.append)
        bus.subscribe(keys.vehicles(PID, "status"), lambda r: status.__setitem__(r.vehicle, r.msg))
        platform.start()

        def modes() -> list[str]:
            return [v.mode for v in platform.backend.snapshot().vehicles]

        assert poll(lambda: modes() == ["leader", "cacc", "cacc", "cacc"], 60.0), modes()
        # 1. a forged 1 MB flood from a session without the key.
        size, count, gap = FLOOD
        with Bus(
            [], list(platform.endpoints.vehicles), b"not the platoon key!!", vehicles=4
        ) as evil:
            time.sleep(0.5)
            # The flood's start in platform time, read once it begins: the snapshot's mode can
            # come from a follower's newest command while its t is still the beacon before it,
            # so a reading taken as soon as the modes say CACC can precede the switch itself.
            t_flood = [platform.backend.snapshot().vehicles[3].t]
            for k in range(count):
                evil.publish_raw(state2, b"\0" * size, seq=k + 1, attached=b"\0" * 40)
                if k % 5 == 0:
                    notes.setdefault("modes_in_flood", []).append(modes())
                time.sleep(gap)
        t_flood.append(platform.backend.snapshot().vehicles[3].t)
        notes["flood"] = tuple(t_flood)

        cmd = keys.gcs_command(PID)
        # 2. absurd gains, signed by the GCS.
        for text in BAD_GAINS:
            bus.send(cmd, "GcsCommand", command=SET_GAINS, target=3, t0_ns=0, gains_json=text)
        # 3. vehicle 2's key posing as the GCS and as vehicle 1.
        send2 = platform.keyring("vehicle/2").send_key
        assert send2 is not None
        boot = new_boot()
        estop = msgs.encode(
            msgs.make("GcsCommand", seq=1, stamp_ns=wall_ns(), command=ESTOP, target=-1,
                      t0_ns=0, gains_json="")
        )  # fmt: skip
        att = attachment(send2, cmd, estop, boot=boot, seq=1, stamp_ns=wall_ns(), vehicles=4)
        bus.publish_raw(cmd, estop, seq=1, attached=att)
        fake1 = beacon(captured[-1].msg, vehicle=1)
        att = attachment(send2, state1, fake1, boot=boot, seq=1, stamp_ns=wall_ns(), vehicles=4)
        bus.publish_raw(state1, fake1, seq=1, attached=att)
        # 4. absurd beacons, and seq 2^64 - 1, signed with vehicle 2's own key.
        ring2 = platform.keyring("vehicle/2")
        last = captured[-1].msg
        bad = [
            beacon(last, t=math.nan, p=math.nan, v=math.nan),
            beacon(last, p=1e308, v=1e308),
            beacon(last, t=1e308),
        ]
        for k, data in enumerate(bad, start=2):
            att = ring2.sign(state2, data, boot=boot, seq=k, stamp_ns=wall_ns())
            bus.publish_raw(state2, data, seq=k, attached=att)
        top = 2**64 - 1
        data = beacon(captured[-1].msg, seq=top)
        bus.publish_raw(state2, data, seq=top, attached=ring2.sign(
            state2, data, boot=boot, seq=top, stamp_ns=wall_ns()))  # fmt: skip
        n_after_top = len(captured)

        def seen() -> bool:
            s3 = status.get(3)
            return (
                s3 is not None
                and int(s3.gains_refused) >= len(BAD_GAINS)
                and any(s.sender == "vehicle/2" and int(s.oversize) > 0 for s in s3.senders)
            )

        assert poll(seen, 20.0)
        # The real beacons of vehicle 2 still reach the GCS and vehicle 3 after seq 2^64 - 1.
        assert poll(lambda: len(captured) > n_after_top + 20, 20.0)
        poll(lambda: modes() == ["leader", "cacc", "cacc", "cacc"], 10.0)
        notes["after"] = platform.backend.snapshot()
        notes["modes_after"] = modes()
        result = platform.stop()
    return Attacked(bag, result, status, notes)


def senders(a: Attacked, i: int) -> dict[str, Any]:
    out: dict[str, Any] = json.loads((a.bag / f"vehicle{i}" / "summary.json").read_text())
    return out


def test_every_vehicle_exits_cleanly_after_the_attacks(attacked: Attacked) -> None:
    assert attacked.result.clean


def test_absurd_and_unstable_gains_are_refused_on_the_vehicle(attacked: Attacked) -> None:
    s = senders(attacked, 3)
    assert s["gains"] == {"accepted": 0, "refused": len(BAD_GAINS)}
    reasons = [e["gains_refused"] for e in s["events"] if "gains_refused" in e]
    assert any("ka: must be finite" in r for r in reasons)
    assert any("kp: 1e+300 outside the run-time range" in r for r in reasons)
    assert any("internally unstable" in r for r in reasons)
    assert s["fault"] is None
    # The commands stayed finite and the follower kept its configured gains' behaviour.
    key = keys.bag_topic(keys.vehicle(PID, 3, "cmd"))
    u = np.array(
        [(m.decode().u, m.decode().u_applied) for m in bags.read(attacked.bag / "vehicle3", {key})]
    )
    assert np.all(np.isfinite(u))


def test_a_vehicle_key_cannot_pose_as_the_gcs_or_another_vehicle(attacked: Attacked) -> None:
    for i in (0, 1, 2, 3):
        assert senders(attacked, i)["senders"]["gcs"]["forged"] >= 1  # the e-stop
    assert "estop" not in attacked.notes["modes_after"]
    assert senders(attacked, 3)["senders"]["vehicle/1"]["forged"] >= 1


def test_absurd_beacons_are_dropped_and_counted_per_sender(attacked: Attacked) -> None:
    s3 = senders(attacked, 3)["senders"]["vehicle/2"]
    assert s3["invalid"] >= 3
    by_status = {s.sender: s for s in attacked.status[3].senders}
    assert int(by_status["vehicle/2"].invalid) >= 3  # visible to the GCS in status


def test_seq_2_64_minus_1_does_not_blind_the_followers(attacked: Attacked) -> None:
    links = {(ln.sender, ln.receiver): ln for ln in attacked.notes["after"].links}
    assert not links[(2, 3)].stale
    assert attacked.notes["modes_after"] == ["leader", "cacc", "cacc", "cacc"]


def test_a_forged_1mb_flood_is_dropped_before_the_mac_and_control_holds(
    attacked: Attacked,
) -> None:
    s3 = senders(attacked, 3)["senders"]["vehicle/2"]
    assert 0 < s3["oversize"] <= FLOOD[1]
    for modes in attacked.notes["modes_in_flood"]:
        assert modes[1:] == ["cacc", "cacc", "cacc"]
    # No CACC <-> ACC switch of any follower from the flood's start to 1 s after its end
    # (platform time); the old code switched 7 times under this flood.
    t0, t1 = attacked.notes["flood"]
    for i in (1, 2, 3):
        events = senders(attacked, i)["events"]
        switches = [e for e in events if "mode" in e and t0 <= e["t"] <= t1 + 1.0]
        assert switches == [], (i, switches)


def test_the_secret_is_in_no_output_file(attacked: Attacked) -> None:
    secret = b"platoon-secret-in-the-config-0123"
    for path in attacked.bag.rglob("*"):
        if path.is_file():
            assert secret not in path.read_bytes(), path
