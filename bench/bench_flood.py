"""Flood benchmark: controller period p99 of a quiet platoon vs one under a forged 1 MB flood.

Issue 13 item 6: a flood of forged 1 MB messages at 20 MB/s pushed the controller period
to 346 ms and forced 7 CACC <-> ACC switches. Here the paper's platoon (4 real vehicle
processes over Zenoh on loopback, 10 Hz controller and beacons, real time) runs for
``--phase`` seconds quietly, then ``--phase`` seconds while a separate Zenoh session without
the platoon key sends forged 1 MB messages on vehicle 2's beacon key expression (which
vehicles 3 and the GCS subscribe to) at ``--rate`` MB/s. The figure is the 99th percentile
of the followers' controller periods (the ``period`` field of every ``cmd`` message, as
the GCS receives them) in each phase, and their ratio; target <= 2. Mode switches of the
followers in each phase are counted too.

Run: ``.venv/bin/python bench/bench_flood.py [--phase 15] [--rate 20]``; exit status 1
when the ratio is over 2.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from platoonlab.runtime import keys
from platoonlab.runtime.bus import Bus, Received
from platoonlab.runtime.launch import Platform

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper_tpf.toml"
PID = "platoon"
TARGET = 2.0
"""Largest p99 ratio flood / quiet accepted (issue 13)."""


def _config(tmp: Path) -> Path:
    text = PAPER.read_text(encoding="utf-8")
    text = text.replace('kind = "linear"', 'kind = "linear"\nrate = 10.0')
    text = text.replace("[comms]", "[comms]\nrate = 10.0")
    path = tmp / "platoon.toml"
    path.write_text(text, encoding="utf-8")
    return path


class Periods:
    """Controller periods and modes of the followers, per phase."""

    def __init__(self) -> None:
        self.phase = "warmup"
        self.periods: dict[str, list[float]] = {"quiet": [], "flood": []}
        self.modes: dict[str, dict[int, list[int]]] = {"quiet": {}, "flood": {}}
        self.lock = threading.Lock()

    def rx(self, rec: Received) -> None:
        i = rec.vehicle
        if i is None or i == 0 or self.phase not in self.periods:
            return
        with self.lock:
            if float(rec.msg.period) > 0:
                self.periods[self.phase].append(float(rec.msg.period))
            self.modes[self.phase].setdefault(i, []).append(int(rec.msg.mode))


def _switches(modes: dict[int, list[int]]) -> int:
    return sum(int(np.count_nonzero(np.diff(np.array(m)))) for m in modes.values())


def flood(endpoints: list[str], rate: float, size: int, stop: threading.Event) -> int:
    """Send forged ``size``-byte messages at ``rate`` [MB/s] until ``stop``; the count."""
    key = keys.vehicle(PID, 2, "state")
    gap = size / (rate * 1e6)
    sent = 0
    with Bus([], endpoints, b"an attacker without the platoon key", vehicles=4) as evil:
        time.sleep(0.5)  # connected
        junk = b"\xff" * size
        next_t = time.monotonic()
        while not stop.is_set():
            evil.publish_raw(key, junk, seq=sent + 1, attached=b"\0" * 89)
            sent += 1
            next_t += gap
            stop.wait(max(0.0, next_t - time.monotonic()))
    return sent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--phase", type=float, default=15.0, help="seconds per phase")
    parser.add_argument("--rate", type=float, default=20.0, help="flood rate [MB/s]")
    parser.add_argument("--size", type=int, default=1 << 20, help="message size [bytes]")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        periods = Periods()
        with Platform(_config(Path(tmp))) as platform:
            platform.bus.subscribe(keys.vehicles(PID, "cmd"), periods.rx)
            platform.start()
            time.sleep(3.0)  # the followers settle into CACC
            periods.phase = "quiet"
            time.sleep(args.phase)
            stop = threading.Event()
            count: list[int] = []
            attacker = threading.Thread(
                target=lambda: count.append(
                    flood(list(platform.endpoints.vehicles), args.rate, args.size, stop)
                )
            )
            periods.phase = "flood"
            attacker.start()
            time.sleep(args.phase)
            stop.set()
            attacker.join()
            periods.phase = "done"
            dropped = [sum(c.get("oversize", 0) for c in platform.bus.sender_counts().values())]
            platform.stop()
    p99 = {k: float(np.quantile(v, 0.99)) for k, v in periods.periods.items()}
    ratio = p99["flood"] / p99["quiet"]
    sent = count[0] if count else 0
    print(f"forged flood: {sent} messages of {args.size} B in {args.phase:g} s"
          f" ({sent * args.size / args.phase / 1e6:.1f} MB/s); the GCS dropped"
          f" {dropped[0]} as oversize before any MAC")  # fmt: skip
    for phase in ("quiet", "flood"):
        x = np.array(periods.periods[phase])
        print(
            f"{phase:>5}: controller period p50 {np.median(x) * 1e3:.1f} ms,"
            f" p99 {p99[phase] * 1e3:.1f} ms, max {x.max() * 1e3:.1f} ms ({x.size} ticks),"
            f" mode switches {_switches(periods.modes[phase])}"
        )
    print(f"p99 ratio flood / quiet: {ratio:.2f} (target <= {TARGET:g})")
    return 0 if ratio <= TARGET else 1


if __name__ == "__main__":
    sys.exit(main())
