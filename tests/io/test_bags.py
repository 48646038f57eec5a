"""Segmented MCAP recordings: round trip, and what was written survives SIGKILL."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader

from platoonlab.errors import InputError
from platoonlab.io import bags, msgs

TOPIC = "/platoon/p/vehicle/1/heartbeat"


def _beat(seq: int) -> bytes:
    return msgs.encode(
        msgs.make(
            "Heartbeat",
            vehicle=1,
            seq=seq,
            stamp_ns=seq,
            t=0.0,
            mode=0,
            started=True,
            recording=True,
        )
    )


def test_round_trip_over_several_segments(tmp_path: Path) -> None:
    root = tmp_path / "rec"
    with bags.SegmentedWriter(root, segment=1e-6) as w:
        for k in range(1, 6):
            w.write(TOPIC, "Heartbeat", _beat(k), k)
    assert len(bags.segments(root)) == 5
    assert not (root / bags.OPEN_DIR).exists()
    got = list(bags.read(root))
    assert [m.decode().seq for m in got] == [1, 2, 3, 4, 5]
    assert [m.timestamp for m in got] == [1, 2, 3, 4, 5]
    assert bags.topics(root) == {TOPIC: 5}


def test_topic_filter_skips_segments_without_the_topic(tmp_path: Path) -> None:
    root = tmp_path / "rec"
    with bags.SegmentedWriter(root, segment=1e-6) as w:
        w.write(TOPIC, "Heartbeat", _beat(1), 1)
        w.write("/other", "Heartbeat", _beat(2), 2)
    assert [m.topic for m in bags.read(root, {TOPIC})] == [TOPIC]


def test_open_segment_is_invisible_until_closed(tmp_path: Path) -> None:
    w = bags.SegmentedWriter(tmp_path / "rec", segment=60.0)
    w.write(TOPIC, "Heartbeat", _beat(1), 1)
    assert bags.segments(tmp_path / "rec") == []
    w.close()
    assert len(bags.segments(tmp_path / "rec")) == 1


def test_missing_recording_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no complete bag segment"):
        list(bags.read(tmp_path))


WRITER = """
import sys, time
from platoonlab.io import bags, msgs
w = bags.SegmentedWriter(sys.argv[1], segment=0.2)
k = 0
while True:
    k += 1
    m = msgs.make("Heartbeat", vehicle=1, seq=k, stamp_ns=k, t=0.0, mode=0, started=True,
                  recording=True)
    w.write("/platoon/p/vehicle/1/heartbeat", "Heartbeat", msgs.encode(m), time.time_ns())
    if k == 5:
        print("writing", flush=True)
    time.sleep(0.005)
"""


def test_sigkill_leaves_every_closed_segment_readable(tmp_path: Path) -> None:
    root = tmp_path / "rec"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(root)], stdout=subprocess.PIPE)
    assert proc.stdout is not None
    proc.stdout.readline()
    deadline = time.monotonic() + 30
    while len(bags.segments(root)) < 3 and time.monotonic() < deadline:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    found = bags.segments(root)
    assert len(found) >= 3
    seqs = []
    for seg in found:  # each segment is a complete rosbag2 bag on its own
        with Reader(seg) as reader:
            seqs += [msgs.decode(d, c.msgtype).seq for c, _, d in reader.messages()]
    # Nothing lost before the open segment: the sequence starts at 1 without gaps.
    assert seqs == list(range(1, len(seqs) + 1))
    # A new writer continues the numbering and discards the killed process's open segment.
    with bags.SegmentedWriter(root, segment=60.0) as w:
        w.write(TOPIC, "Heartbeat", _beat(10**6), 1)
    assert [m.decode().seq for m in bags.read(root)][-1] == 10**6
