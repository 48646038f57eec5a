"""Runtime benchmark: V2V latency and control-loop jitter on loopback, 4 and 16 vehicles.

Each platoon (the paper's gains, MPF r = 2, 10 Hz controller and beacons, real time) runs
for ``--duration`` seconds with a bag; the V2V latency is the receive stamp minus the send
stamp of every beacon a vehicle recorded (signing, CDR, Zenoh, netem queueing excluded:
the receive stamp is taken in the Zenoh callback), the jitter is the controller's and the
low-level loop's period deviation. Peers measured in the same run, on the same machine:

- latency: raw Zenoh put -> subscriber callback from another process over loopback TCP,
  with a payload of the same size and no signing or CDR (the bus without our stack);
- jitter: a bare Python loop sleeping to the same 10 Hz grid in this process.

Run: ``.venv/bin/python bench/bench_runtime.py [--duration 10]``.
"""

from __future__ import annotations

import argparse
import json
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="seconds per platoon")
    parser.add_argument("--sizes", type=int, nargs="+", default=[4, 16])
    args = parser.parse_args()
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
