"""Runtime benchmark: V2V latency and control-loop jitter on loopback, 4 and 16 vehicles.

Each platoon (the paper's gains, MPF r = 2, 10 Hz controller and beacons, real time) runs
for ``--duration`` seconds with a bag; the V2V latency is the receive stamp minus the send
stamp of every beacon a vehicle recorded (signing, CDR, Zenoh, netem queueing excluded:
the receive stamp is taken in the Zenoh callback), the jitter is the controller's and the
low-level loop's period deviation. Peers measured in the same run, on the same machine:

- latency: raw Zenoh put -> subscriber callback from another process over loopback TCP,
  with a payload of the same size and no signing or CDR (the bus without our stack);
- jitter: a bare Python loop sleeping to the same 10 Hz grid in this process.

CPU cost (``--cpu``): the CPU seconds each vehicle process spends per platform second, for
this tree and, with ``--baseline REV``, for the tree of commit ``REV`` (``git archive`` into
a temporary folder, run with the same interpreter and packages), measured alternately in
the same run (``--repeat`` rounds each), with and without a bag. The peer is the baseline.

Run: ``.venv/bin/python bench/bench_runtime.py [--duration 10]``;
``.venv/bin/python bench/bench_runtime.py --cpu --baseline d26a305 --sizes 4 16``.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import zenoh

from platoonlab.io import bags
from platoonlab.runtime import keys
from platoonlab.runtime.bus import zenoh_config
from platoonlab.runtime.launch import Platform

ROOT = Path(__file__).resolve().parents[1]


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


PUBLISHER = """
import sys, time, zenoh
from platoonlab.runtime.bus import zenoh_config
with zenoh.open(zenoh_config([], [sys.argv[1]])) as s:
    pub = s.declare_publisher("bench/raw")
    time.sleep(1.0)
    pad = bytes(int(sys.argv[3]) - 8)
    for _ in range(int(sys.argv[2])):
        pub.put(time.time_ns().to_bytes(8, "little") + pad)
        time.sleep(0.002)
    time.sleep(0.5)
"""


def raw_zenoh_latency(count: int = 2000, size: int = 77) -> np.ndarray:
    """One-way put -> callback latency [s] of raw Zenoh from another process (loopback TCP),
    payload of ``size`` bytes (a CDR VehicleState is 77), no signing, no CDR."""
    ep = f"tcp/127.0.0.1:{_port()}"
    got: list[float] = []

    def on_sample(sample: zenoh.Sample) -> None:
        sent = int.from_bytes(sample.payload.to_bytes()[:8], "little")
        got.append((time.time_ns() - sent) * 1e-9)

    with zenoh.open(zenoh_config([ep], [])) as a:
        a.declare_subscriber("bench/raw", on_sample)
        subprocess.run([sys.executable, "-c", PUBLISHER, ep, str(count), str(size)], check=True)
    return np.array(got)


def bare_loop_jitter(period: float, duration: float, stop: threading.Event) -> np.ndarray:
    """Period deviations [s] of a bare sleeping loop on a fixed grid."""
    out = []
    nxt = time.monotonic()
    last = None
    end = nxt + duration
    while not stop.is_set() and time.monotonic() < end:
        nxt += period
        time.sleep(max(0.0, nxt - time.monotonic()))
        now = time.monotonic()
        if last is not None:
            out.append(abs(now - last - period))
        last = now
    return np.array(out)


def write_config(n: int, folder: Path) -> Path:
    text = (ROOT / "examples" / "paper_tpf.toml").read_text(encoding="utf-8")
    text = text.replace("vehicles = 4 ", f"vehicles = {n} ")
    text = text.replace('kind = "linear"', 'kind = "linear"\nrate = 10.0')
    text = text.replace("[comms]", "[comms]\nrate = 10.0")
    path = folder / f"platoon{n}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def run_platoon(n: int, duration: float, folder: Path) -> dict[str, float]:
    cfg = write_config(n, folder)
    bag = folder / f"bag{n}"
    stop = threading.Event()
    bare: list[np.ndarray] = []
    peer = threading.Thread(
        target=lambda: bare.append(bare_loop_jitter(0.1, duration, stop)), daemon=True
    )
    with Platform(cfg, bag=bag, startup_timeout=120.0) as platform:
        platform.start()
        peer.start()
        platform.wait(duration)
        result = platform.stop()
    stop.set()
    peer.join()
    if not result.clean:
        raise SystemExit(f"{n} vehicles: unclean exit {result.returncodes}")
    lat = []
    for i in range(n):
        topics = {keys.bag_topic(keys.vehicle("platoon", j, "state")) for j in range(n) if j != i}
        for m in bags.read(bag / f"vehicle{i}", topics):
            lat.append((m.timestamp - m.decode().stamp_ns) * 1e-9)
    ctrl, low = [], []
    for i in range(n):
        loops = json.loads((bag / f"vehicle{i}" / "summary.json").read_text())["loops"]
        ctrl.append(loops["controller"]["p99_dev"])
        low.append(loops["lowlevel"]["p99_dev"])
    x = np.array(lat)
    return {
        "v2v_median": float(np.median(x)),
        "v2v_p99": float(np.quantile(x, 0.99)),
        "ctrl_p99_dev": statistics.median(ctrl),
        "low_p99_dev": statistics.median(low),
        "bare_p99_dev": float(np.quantile(bare[0], 0.99)) if bare and bare[0].size else np.nan,
    }


CPU_PROBE = """
import json, sys, time
from pathlib import Path
import psutil
from platoonlab.runtime.launch import Platform
cfg, bag, duration = Path(sys.argv[1]), sys.argv[2], float(sys.argv[3])
with Platform(cfg, bag=Path(bag) if bag != "-" else None, startup_timeout=300.0) as platform:
    platform.start()
    time.sleep(3.0)  # past the start-up and the first compilations
    procs = psutil.Process().children()
    t0 = [sum(p.cpu_times()[:2]) for p in procs]
    w0 = time.monotonic()
    time.sleep(duration)
    t1 = [sum(p.cpu_times()[:2]) for p in procs]
    wall = time.monotonic() - w0
    result = platform.stop()
print(json.dumps({"cpu": [(b - a) / wall for a, b in zip(t0, t1)], "clean": result.clean,
                  "missed": [m.get("controller", (0, 0))[1] for m in result.missed]}))
"""


def cpu_cost(src: Path, cfg: Path, bag: Path | None, duration: float) -> dict[str, object]:
    """CPU seconds per vehicle per platform second (real time: time_scale 1) of the package
    in ``src``, and the controller's missed deadlines per vehicle."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    proc = subprocess.run(
        [sys.executable, "-c", CPU_PROBE, str(cfg), str(bag) if bag else "-", str(duration)],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        raise SystemExit(f"cpu probe of {src} failed: {proc.stderr.strip().splitlines()[-1:]}")
    out: dict[str, object] = json.loads(proc.stdout.strip().splitlines()[-1])
    return out


def baseline_tree(rev: str, folder: Path) -> Path:
    """The package sources of commit ``rev``, extracted into ``folder`` (its ``src``)."""
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, "src"], capture_output=True, check=False
    )
    if archive.returncode != 0:
        raise SystemExit(f"--baseline {rev}: {archive.stderr.decode().strip()}")
    folder.mkdir(parents=True, exist_ok=True)
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive.stdout, check=True)
    return folder / "src"


def cpu_main(args: argparse.Namespace, tmp: Path) -> None:
    trees = {"this tree": ROOT / "src"}
    if args.baseline:
        trees[f"baseline {args.baseline}"] = baseline_tree(args.baseline, tmp / "baseline")
    for n in args.sizes:
        cfg = write_config(n, tmp)
        for bagged in (False, True):
            costs: dict[str, list[float]] = {name: [] for name in trees}
            missed: dict[str, list[int]] = {name: [] for name in trees}
            for k in range(args.repeat):
                for name, src in trees.items():  # alternately: the same machine state
                    bag = tmp / f"bag-{n}-{k}-{len(costs[name])}-{abs(hash(name))}"
                    r = cpu_cost(src, cfg, bag if bagged else None, args.duration)
                    costs[name].append(statistics.median(r["cpu"]))  # type: ignore[arg-type]
                    missed[name].append(max(r["missed"]))  # type: ignore[type-var, arg-type]
            line = f"{n:>3} vehicles, {'with' if bagged else 'no':>4} bag:"
            for name in trees:
                line += (
                    f"  {name} {statistics.median(costs[name]):.4f} CPU s per vehicle per s"
                    f" (max missed controller deadlines {max(missed[name])})"
                )
            if args.baseline:
                new, old = (statistics.median(c) for c in costs.values())
                line += f"  ratio this/baseline {new / old:.2f}"
            print(line, flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="seconds per platoon")
    parser.add_argument("--sizes", type=int, nargs="+", default=[4, 16])
    parser.add_argument("--cpu", action="store_true", help="measure the CPU cost instead")
    parser.add_argument("--baseline", metavar="REV", help="with --cpu: also measure commit REV")
    parser.add_argument("--repeat", type=int, default=3, help="with --cpu: rounds per tree")
    args = parser.parse_args()
    if args.cpu:
        with tempfile.TemporaryDirectory() as tmp:
            cpu_main(args, Path(tmp))
        return
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            r = run_platoon(n, args.duration, Path(tmp))
            raw = raw_zenoh_latency()
            raw_med, raw_p99 = float(np.median(raw)), float(np.quantile(raw, 0.99))
            print(f"{n} vehicles, {args.duration:g} s real time on loopback")
            print(
                f"  V2V latency   median {r['v2v_median'] * 1e3:7.3f} ms"
                f"  p99 {r['v2v_p99'] * 1e3:7.3f} ms"
            )
            print(
                f"  raw Zenoh     median {raw_med * 1e3:7.3f} ms  p99 {raw_p99 * 1e3:7.3f} ms"
                f"   (ours / raw: median x{r['v2v_median'] / raw_med:.1f},"
                f" p99 x{r['v2v_p99'] / raw_p99:.1f})"
            )
            print(
                f"  jitter p99 |period dev|: controller 10 Hz {r['ctrl_p99_dev'] * 1e3:.2f} ms,"
                f" lowlevel 50 Hz {r['low_p99_dev'] * 1e3:.2f} ms;"
                f" bare 10 Hz sleep loop {r['bare_p99_dev'] * 1e3:.2f} ms"
                f" (controller / bare x{r['ctrl_p99_dev'] / r['bare_p99_dev']:.1f})"
            )


if __name__ == "__main__":
    main()
