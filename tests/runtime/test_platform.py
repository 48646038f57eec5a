"""The platform as real processes: the paper's scenario, faults, attacks, e-stop, SIGKILL.

Two launches, each a module-scoped fixture (about 20 s and 15 s of wall clock):

- ``paper_run``: the paper's experiment (examples/paper_tpf.toml, table two_pf_parameters)
  at ``time_scale = 3`` for 48 s of platform time (16 s wall), stopped with SIGINT.
  The simulator runs the very same config. (The leader's brake-to-stop at 40 s makes
  vehicle 1 touch the leader at about 54.5 s in the simulator too, so the run ends at 48 s.)
- ``fault_run``: the same platoon with an impaired link 0 -> 2; at 10 s vehicle 1 is
  SIGKILLed, then forged, replayed and malformed messages are injected, a bad gain is
  refused and the GCS sends an e-stop.
"""

from __future__ import annotations

import itertools
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import platoonlab
from platoonlab.config import Config, load_config
from platoonlab.errors import ConfigError
from platoonlab.gcs.snapshot import Snapshot as PlatoonSnapshot
from platoonlab.io import bags, msgs
from platoonlab.runtime import keys
from platoonlab.runtime.auth import attachment
from platoonlab.runtime.bus import Received
from platoonlab.runtime.clock import wall_ns
from platoonlab.runtime.launch import LaunchResult, Platform

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"
SCALE = 3.0
PID = "platoon"
ESTOP = msgs.constant("GcsCommand", "ESTOP")
MODE_ESTOP = msgs.constant("VehicleState", "MODE_ESTOP")

# Tolerance of the platform's gaps against the simulator's, and why. Both run the same
# controller law at 10 Hz on 10 Hz beacons with Δ = 0.05 s; they differ in (a) the phase
# of the beacons against the control ticks (the simulator's coincide, the processes' do
# not: up to one beacon period, 0.1 s, of extra data age), and (b) loop jitter. An extra
# delay δ shifts the gap by about δ |v_{i-1} - v_i| plus the lag of the response; here
# |v_{i-1} - v_i| < 0.35 m/s (simulated, t < 48 s), so δ = 0.1 s gives about 0.035 m.
# A second shift of the same size: the leader takes each segment of u_0(t) at its first
# 10 Hz control tick after the segment starts, up to 0.1 s later than the simulator's
# grid, and the whole platoon's response moves with it. The phases are drawn anew by each
# launch (measured here over 6 runs: RMS 0.004-0.062 m, p95 0.007-0.114 m). Third, (b):
# "real time" below allows the controller's period to deviate by up to half a period,
# 0.05 s, which is δ = 0.05 s more, 0.0175 m (a fresh-clone run measured RMS 0.076 m,
# p95 0.140 m, with the loops in real time). So while the loops run in real time
# (controller p99 period deviation below half a period) we allow the three shifts
# together, 0.035 + 0.035 + 0.0175 = 0.0875 m, in RMS and twice that at the 95th
# percentile. On an overloaded machine
# (stalls of every process for up to a second were seen on the shared 2-core host) a
# stalled process is a stalled controller: the plant keeps moving under the held command,
# as a car would, and vehicles may fall back to ACC meanwhile; there only the median
# (the three shifts together, 0.0875 m: a fresh-clone CI run on a busy host measured
# 0.050 m for vehicle 2) and safety (no collision) are held, and the measured figures are printed.
# Likewise at most 2 % (loaded: 10 %) of control ticks may lack a range reading.
GAP_RMS = 0.0875  # [m]
GAP_P95 = 2 * GAP_RMS  # [m]
GAP_MEDIAN = GAP_RMS  # [m]
REAL_TIME_DEV = 0.5  # controller p99 |period - 0.1 s| / 0.1 s below which the run is real time


def _config(tmp: Path, extra: str = "") -> Path:
    text = PAPER.read_text(encoding="utf-8")
    text = text.replace('kind = "linear"', 'kind = "linear"\nrate = 10.0')
    text = text.replace("[comms]", "[comms]\nrate = 10.0")
    # The law's own run, held to the simulator's: the safety supervisor (on in launch by
    # default) switches on thresholds of fused estimates, so a run that the barrier touches
    # differs from the simulation by whole interventions (measured: vehicle 1's gap median
    # 0.08 m, p95 0.73 m); the supervisor has its own tests (tests/step/test_safety.py,
    # tests/runtime/test_supervisor.py) and the bag comparison runs with it on
    # (tests/experiment/test_launch_compare.py).
    text += f"\n[safety]\nenabled = false\n\n[runtime]\ntime_scale = {SCALE}\n{extra}"
    path = tmp / "platoon.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _until(
    platform: Platform, ready: Callable[[PlatoonSnapshot], bool], timeout: float = 60.0
) -> PlatoonSnapshot:
    """The GCS snapshot once ``ready`` holds, polled every 0.1 s; after ``timeout`` [s] the
    last one, so that the tests that read it say what was wrong."""
    end = time.monotonic() + timeout
    snap = platform.backend.snapshot()
    while not ready(snap) and time.monotonic() < end:
        time.sleep(0.1)
        snap = platform.backend.snapshot()
    return snap


def _series(root: Path, i: int, topic: str, field: str) -> tuple[np.ndarray, np.ndarray]:
    key = keys.bag_topic(keys.vehicle(PID, i, topic))
    rows = [(m.decode().t, getattr(m.decode(), field)) for m in bags.read(root, {key})]
    arr = np.array(rows, dtype=float).reshape(-1, 2)
    return arr[:, 0], arr[:, 1]


@dataclass
class Run:
    config: Config
    bag: Path
    result: LaunchResult
    snaps: dict[str, PlatoonSnapshot]
    notes: dict[str, Any]

    def summary(self, i: int) -> dict[str, Any]:
        out: dict[str, Any] = json.loads((self.bag / f"vehicle{i}" / "summary.json").read_text())
        return out


# --------------------------------------------------------------------------- paper run
@pytest.fixture(scope="module")
def paper_run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    tmp = tmp_path_factory.mktemp("paper")
    path = _config(tmp)
    bag = tmp / "bag"
    updates: list[PlatoonSnapshot] = []
    with Platform(path, bag=bag) as platform:
        remove = platform.backend.on_update(updates.append)
        platform.start()
        platform.wait(duration=48.0)
        remove()
        snap = platform.backend.snapshot()
        result = platform.stop()
    return Run(load_config(path), bag, result, {"end": snap}, {"updates": updates})


def test_sigint_stops_every_vehicle_cleanly(paper_run: Run) -> None:
    assert paper_run.result.returncodes == (0, 0, 0, 0)
    assert paper_run.result.clean
    for i in range(4):  # written after the clean exit only
        assert paper_run.summary(i)["vehicle"] == i


def test_bag_holds_every_topic_of_every_vehicle(paper_run: Run) -> None:
    recs = bags.recordings(paper_run.bag)
    assert set(recs) == {"gcs", "vehicle0", "vehicle1", "vehicle2", "vehicle3"}
    cfg = paper_run.config
    for i in range(4):
        own = bags.topics(recs[f"vehicle{i}"])
        for topic in keys.TOPICS:
            assert own.get(keys.bag_topic(keys.vehicle(PID, i, topic)), 0) > 0, (i, topic)
        for j in cfg.topology.neighbors[i]:  # received beacons, with receive stamps
            assert own.get(keys.bag_topic(keys.vehicle(PID, j, "state")), 0) > 100
    gcs = bags.topics(recs["gcs"])
    assert gcs[keys.bag_topic(keys.gcs_command(PID))] == 1  # START
    for i in range(4):
        assert gcs[keys.bag_topic(keys.vehicle(PID, i, "heartbeat"))] > 0


def test_received_beacons_carry_send_stamps_before_receive_stamps(paper_run: Run) -> None:
    key = keys.bag_topic(keys.vehicle(PID, 1, "state"))
    msgs_ = list(bags.read(paper_run.bag / "vehicle2", {key}))
    delays = np.array([(m.timestamp - m.decode().stamp_ns) * 1e-9 for m in msgs_])
    assert np.all(delays > 0)
    print(f"\nV2V 1->2 on loopback: median {np.median(delays) * 1e3:.2f} ms")


def test_gaps_follow_the_simulator(paper_run: Run) -> None:
    # The launched vehicles ran their safety supervisor ("auto": on in the runtime); so does
    # the simulation they are held to.
    cfg = paper_run.config
    sim = platoonlab.simulate(cfg.replace({"safety.enabled": cfg.safety.active(runtime=True)}))
    real_time = all(
        paper_run.summary(i)["loops"]["controller"]["p99_dev"] < REAL_TIME_DEV * 0.1
        for i in range(4)
    )
    for i in range(1, 4):
        t, gap = _series(paper_run.bag / f"vehicle{i}", i, "cmd", "gap")
        k = (t > 0.5) & (t < 47.5)
        assert k.sum() > 200  # 10 Hz over 47 s, allowing for missed ticks
        lost = np.isnan(gap[k])  # the predecessor's process stalled beyond gap_timeout
        assert lost.mean() <= (0.02 if real_time else 0.10)
        d = np.abs(gap[k][~lost] - np.interp(t[k][~lost], sim.t, sim.gap[:, i]))
        p50, p95 = np.quantile(d, 0.5), np.quantile(d, 0.95)
        rms = math.sqrt(float(np.mean(d * d)))
        print(
            f"\nvehicle {i}: |gap - simulated gap| median {p50:.3f} m, p95 {p95:.3f} m,"
            f" rms {rms:.3f} m, max {d.max():.3f} m ({'real time' if real_time else 'loaded'})"
        )
        assert p50 <= GAP_MEDIAN
        if real_time:
            assert p95 <= GAP_P95
            assert rms <= GAP_RMS
        else:
            assert np.nanmin(gap[k]) > 0.0  # no collision, however late the loops ran


def test_followers_run_cacc_nearly_all_the_time(paper_run: Run) -> None:
    # The [controller] law runs in CACC and, at rest before the leader's step, STOPPED.
    law = [msgs.constant("VehicleState", f"MODE_{name}") for name in ("CACC", "STOPPED")]
    for i in range(1, 4):
        t, mode = _series(paper_run.bag / f"vehicle{i}", i, "cmd", "mode")
        share = float(np.mean(np.isin(mode[t > 0.5], law)))
        print(f"\nvehicle {i}: the CACC law {share:.1%} of the control ticks")
        assert share >= 0.9


def test_loop_jitter_is_reported(paper_run: Run) -> None:
    for i in range(4):
        loops = paper_run.summary(i)["loops"]
        for name, rate in (("controller", 10.0), ("lowlevel", 50.0)):
            s = loops[name]
            assert s["nominal"] == pytest.approx(1 / rate)
            assert s["ticks"] > 0
            print(
                f"\nvehicle {i} {name} ({rate:g} Hz): period {s['mean'] * 1e3:.1f} ms"
                f" ± {s['std'] * 1e3:.1f} ms, p99 |dev| {s['p99_dev'] * 1e3:.1f} ms"
            )


def test_gcs_snapshot_shows_the_moving_platoon(paper_run: Run) -> None:
    snap = paper_run.snaps["end"]
    # A follower may be in ACC for a moment when a loaded host stalls its predecessor.
    assert snap.vehicles[0].mode == "leader"
    assert all(v.mode in ("cacc", "acc") for v in snap.vehicles[1:])
    assert all(v.alive for v in snap.vehicles)
    assert all(v.v > 0.5 for v in snap.vehicles)
    assert len(snap.links) == len(paper_run.config.topology.links())
    json.dumps(snap.to_dict())  # JSON-ready for the web GCS
    updates = paper_run.notes["updates"]
    # Pushed at update_rate = 10 Hz (wall clock) for 16 s: well over 50 snapshots, in order.
    assert len(updates) > 50
    assert all(a.stamp_ns < b.stamp_ns for a, b in itertools.pairwise(updates))


# --------------------------------------------------------------------------- fault run
@pytest.fixture(scope="module")
def fault_run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    tmp = tmp_path_factory.mktemp("fault")
    # The link 0 -> 2 gets emulated loss and a longer delay ([[comms.links]]).
    link = "\n[[comms.links]]\nfrom = 0\nto = 2\ndelay = 0.2\nloss = 0.3\n"
    path = _config(tmp, "heartbeat_timeout = 0.6\n" + link)
    bag = tmp / "bag"
    snaps: dict[str, PlatoonSnapshot] = {}
    notes: dict[str, Any] = {}
    with Platform(path, bag=bag) as platform:
        captured: list[Received] = []
        state2 = keys.vehicle(PID, 2, "state")
        platform.bus.subscribe(state2, captured.append)
        platform.start()
        platform.wait(duration=10.0)
        snaps["before"] = platform.backend.snapshot()
        platform.procs[1].kill()  # SIGKILL vehicle 1
        # Until the GCS and the followers have noticed (the tests below check the details).
        snaps["killed"] = _until(
            platform,
            lambda s: (
                not s.vehicles[1].alive
                and s.vehicles[2].mode == "stop"
                and abs(s.vehicles[2].v) < 0.02
                and s.vehicles[3].mode == "acc"
            ),
        )
        dropped_before = sum(v.dropped for v in snaps["killed"].vehicles)
        # Attacks on the surviving vehicles.
        key_cmd = keys.gcs_command(PID)
        forged = msgs.encode(
            msgs.make(
                "GcsCommand",
                seq=2**62,
                stamp_ns=0,
                command=ESTOP,
                target=-1,
                t0_ns=0,
                gains_json="",
            )
        )
        platform.bus.publish_raw(
            key_cmd,
            forged,
            seq=2**62,
            attached=attachment(
                b"not the key" * 3, key_cmd, forged, boot=1, seq=2**62, stamp_ns=wall_ns(),
                vehicles=4,
            ),
        )  # fmt: skip
        old = captured[len(captured) // 2]  # a beacon vehicle 3 accepted long ago
        platform.bus.publish_raw(state2, old.data, seq=int(old.msg.seq), attached=old.attached)
        junk = b"\x00\x01\x00\x00junk"
        # An authentic MAC (vehicle 2's key) on an undecodable payload.
        seq = int(captured[-1].msg.seq) + 10**6
        att = platform.keyring("vehicle/2").sign(state2, junk, boot=1, seq=seq, stamp_ns=wall_ns())
        platform.bus.publish_raw(state2, junk, seq=seq, attached=att)
        # Until the drops are counted (LinkStats, 1 Hz): the attacks have been handled.
        snaps["attacked"] = _until(
            platform, lambda s: sum(v.dropped for v in s.vehicles) > dropped_before
        )
        seq_before = platform.bus.next_seq(key_cmd)
        with pytest.raises(ConfigError, match="kp"):
            platform.backend.set_gains({"kp": -1.0})
        notes["bad_gain_sent"] = platform.bus.next_seq(key_cmd) != seq_before
        platform.backend.command("estop")
        snaps["estop"] = _until(
            platform,
            lambda s: all(
                v.mode == "estop" and abs(v.v) < 0.02 for k, v in enumerate(s.vehicles) if k != 1
            ),
        )
        result = platform.stop()
    return Run(load_config(path), bag, result, snaps, notes)


def test_emulated_link_loss_and_delay_are_measured(fault_run: Run) -> None:
    links = {(ln.sender, ln.receiver): ln for ln in fault_run.snaps["before"].links}
    # Bernoulli(0.3) over about 100 beacons (10 s at 10 Hz): 4 sigma = 4 sqrt(0.21 / 100).
    assert links[(0, 2)].loss == pytest.approx(0.3, abs=0.19)
    assert links[(1, 2)].loss == 0.0
    # The newest usable beacon on 0 -> 2 is at least its emulated delay old.
    assert links[(0, 2)].age >= 0.2
    # Stale exactly when older than the timeout (5 beacons: 0.5 s); with 30 % loss a run
    # of three lost beacons on top of the 0.2 s delay makes the link stale for a moment.
    assert links[(0, 2)].stale == (links[(0, 2)].age > 0.5)


def test_killed_vehicle_is_lost_at_the_gcs(fault_run: Run) -> None:
    assert fault_run.snaps["before"].vehicles[1].mode == "cacc"
    v1 = fault_run.snaps["killed"].vehicles[1]
    assert (v1.alive, v1.mode) == (False, "lost")
    assert all(v.alive for k, v in enumerate(fault_run.snaps["killed"].vehicles) if k != 1)


def test_followers_of_the_dead_vehicle_fall_back_or_stop(fault_run: Run) -> None:
    snap = fault_run.snaps["killed"].vehicles
    # Vehicle 2 lost both its predecessor's beacons and its range reading: safe stop.
    assert snap[2].mode == "stop"
    assert snap[2].v == pytest.approx(0.0, abs=0.02)
    # Vehicle 3 (TPF: listens to 2 and 1) lost vehicle 1's beacons: ACC on its radar.
    assert snap[3].mode == "acc"
    t, gap = _series(fault_run.bag / "vehicle3", 3, "cmd", "gap")
    assert np.nanmin(gap[t > 0.5]) > 0.3  # no collision behind the stopping vehicle 2


def test_sigkilled_vehicle_left_a_readable_bag(fault_run: Run) -> None:
    assert fault_run.result.returncodes[1] == -9
    assert not (fault_run.bag / "vehicle1" / "summary.json").exists()
    t, _ = _series(fault_run.bag / "vehicle1", 1, "state", "p")
    # Segments are closed every runtime.bag_segment = 2 s of wall clock (6 s platform time);
    # vehicle 1 ran 10 s of platform time, so at least its first 4 s are in the bag.
    assert t.size > 30
    assert np.all(np.diff(t) >= 0)


def test_forged_replayed_and_malformed_messages_are_dropped(fault_run: Run) -> None:
    for i in (0, 2, 3):
        assert fault_run.summary(i)["dropped"]["forged"] >= 1  # the forged e-stop
    dropped3 = fault_run.summary(3)["dropped"]
    assert dropped3["replayed"] >= 1
    assert dropped3["malformed"] >= 1
    # The forged e-stop changed nothing; the vehicles kept running their modes.
    assert "estop" not in [v.mode for v in fault_run.snaps["attacked"].vehicles]
    assert fault_run.snaps["attacked"].vehicles[3].mode == "acc"
    # The malformed message did not advance the replay window: 2 -> 3 still delivers.
    links = {(ln.sender, ln.receiver): ln for ln in fault_run.snaps["attacked"].links}
    assert not links[(2, 3)].stale


def test_bad_gain_is_refused_before_sending(fault_run: Run) -> None:
    assert fault_run.notes["bad_gain_sent"] is False


def test_estop_stops_every_vehicle_within_one_control_period(fault_run: Run) -> None:
    for i in (0, 2, 3):
        view = fault_run.snaps["estop"].vehicles[i]
        assert view.mode == "estop"
        assert view.v == pytest.approx(0.0, abs=0.02)
        events = [e for e in fault_run.summary(i)["events"] if e.get("command") == ESTOP]
        rx_t = events[-1]["rx_t"]  # the real one (the forged one never arrived as an event)
        assert len(events) == 1
        t, mode = _series(fault_run.bag / f"vehicle{i}", i, "cmd", "mode")
        # The first control tick after the e-stop arrived already commands it...
        assert mode[t > rx_t][0] == MODE_ESTOP
        # ... and the low-level loop (50 Hz) brakes from its next tick on.
        tl, u = _series(fault_run.bag / f"vehicle{i}", i, "truth", "u")
        _, v = _series(fault_run.bag / f"vehicle{i}", i, "truth", "v")
        after = tl > rx_t
        if v[after][0] > 0.01:  # vehicles 2 and 3 were already at rest
            assert u[after][1] < 0
        print(
            f"\nvehicle {i}: e-stop commanded {(t[t > rx_t][0] - rx_t) * 1e3:.0f} ms after it"
            " arrived (platform time)"
        )
