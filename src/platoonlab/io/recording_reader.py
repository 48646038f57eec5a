"""Read a recorded run -- ROS 1 ``.bag``, rosbag2 (sqlite3 or MCAP, folder or file), CSV --
into one :class:`~platoonlab.experiment.tracks.Recording` (writing one as a bag:
:mod:`platoonlab.io.recording_writer`).

Which topic and field holds which signal comes from ``[experiment]``
(:mod:`platoonlab.experiment.topics`). Accepted paths:

- a ROS 1 ``.bag`` file, a rosbag2 folder (with ``metadata.yaml``), a ``.mcap`` or ``.db3`` file;
- a folder of such bags (one per robot, or the per-process segment folders that
  ``platoonlab launch --bag`` writes): every bag in it is read and the messages merged;
- a ``.csv`` file with columns ``t, vehicle`` and any of ``p, v, a, u, gap`` (SI units,
  one row per sample; empty cells are missing samples), and optionally next to it
  ``<name>_links.csv`` with columns ``sender, receiver, seq, sent, received`` [s].

Every failure -- missing file, corrupt or truncated bag, a topic map naming a topic the bag
does not have -- is one :class:`~platoonlab.errors.InputError` line.
"""

from __future__ import annotations

import csv
import functools
import re
import sqlite3
import struct
from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from platoonlab.config import ExperimentSection
from platoonlab.errors import InputError
from platoonlab.experiment.topics import TopicMap, count_vehicles, resolve
from platoonlab.experiment.tracks import SIGNALS, LinkTrack, Recording, Series, VehicleTrack

BAG_SUFFIXES = (".bag", ".mcap", ".db3")

# What a damaged bag makes rosbags (and the storage libraries under it) raise.
_BAG_ERRORS: tuple[type[BaseException], ...] = (
    OSError,
    EOFError,
    ValueError,
    KeyError,
    IndexError,
    TypeError,
    AttributeError,
    struct.error,
    OverflowError,
    sqlite3.Error,
    UnicodeDecodeError,
)


def _rosbags_errors() -> tuple[type[BaseException], ...]:
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error
    from rosbags.serde import SerdeError
    from rosbags.typesys import TypesysError

    return (AnyReaderError, Reader1Error, Reader2Error, SerdeError, TypesysError, *_BAG_ERRORS)


def read_recording(
    path: str | Path, section: ExperimentSection | None = None, n: int | None = None
) -> Recording:
    """The recording at ``path`` with ``n`` vehicles (None: as many as the bag holds)."""
    sec = section if section is not None else ExperimentSection()
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such recording")
    if p.is_file() and p.suffix.lower() == ".csv":
        return read_csv(p, sec, n)
    bags = find_bags(p)
    if not bags:
        raise InputError(
            f"{p}: not a recording (expected a .bag, .mcap, .db3 or .csv file, or a rosbag2 folder)"
        )
    return read_bags(bags, sec, n, source=str(p))


def find_bags(path: Path) -> list[Path]:
    """The bags at ``path``: itself, or every bag below a folder (sorted)."""
    if path.is_file():
        return [path] if path.suffix.lower() in BAG_SUFFIXES else []
    if (path / "metadata.yaml").is_file():
        return [path]
    found: list[Path] = []
    for child in sorted(path.iterdir()):
        if child.name.startswith("."):
            continue  # e.g. the recorder's .open/ segment still being written
        if child.is_dir():
            found.extend(find_bags(child))
        elif child.suffix.lower() == ".bag":
            found.append(child)
    if any(b.is_dir() for b in found):
        return found
    # A folder holding only storage files: each .mcap/.db3 is a bag of its own.
    return found + [c for c in sorted(path.iterdir()) if c.suffix.lower() in (".mcap", ".db3")]


# --------------------------------------------------------------------------- bags
def _open(paths: Sequence[Path]) -> Any:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    ros1 = all(p.suffix == ".bag" for p in paths)
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if not ros1:
        from platoonlab.io import msgs

        store = msgs.typestore()
    reader = AnyReader(list(paths), default_typestore=store)
    reader.open()
    return reader


def _owner(bag: Path, root: Path | None) -> int | None:
    """Vehicle ``k`` when the bag lies in a folder ``vehicle<k>`` (``platoonlab launch``)."""
    parts = bag.relative_to(root).parts if root is not None and bag != root else bag.parts
    for part in reversed(parts):
        m = re.fullmatch(r"vehicle(\d+)", part)
        if m:
            return int(m.group(1))
    return None


def _readers(bags: Sequence[Path], root: Path | None) -> list[tuple[list[Path], int | None]]:
    """Groups that one AnyReader opens together (ROS 1 bags of one owner, or one rosbag2
    each), with the vehicle that recorded them (None: unknown)."""
    ros1: dict[int | None, list[Path]] = defaultdict(list)
    groups: list[tuple[list[Path], int | None]] = []
    for b in bags:
        if b.suffix == ".bag":
            ros1[_owner(b, root)].append(b)
        else:
            groups.append(([b], _owner(b, root)))
    return [(paths, owner) for owner, paths in ros1.items()] + groups


def _guard(where: str, fn: Callable[[], Any]) -> Any:
    try:
        return fn()
    except InputError:
        raise
    except _rosbags_errors() as exc:
        detail = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"{where}: corrupt or truncated bag ({detail})") from None


def read_bags(
    bags: Sequence[Path], section: ExperimentSection, n: int | None, source: str = ""
) -> Recording:
    """Merge the messages of ``bags`` into one :class:`Recording` (see the module docstring)."""
    groups = _readers(bags, Path(source) if source else None)
    readers: list[Any] = []
    try:
        for g, _ in groups:
            readers.append(_guard(str(g[0]), functools.partial(_open, g)))
        topics: dict[str, str] = {}
        for r in readers:
            topics.update({c.topic: c.msgtype for c in r.connections})
        count = n if n is not None else count_vehicles(section, topics)
        tmap = resolve(section, count, topics)
        collected = _Collector(tmap, section)
        for (g, owner), r in zip(groups, readers, strict=True):
            _guard(str(g[0]), functools.partial(collected.read, r, owner))
    finally:
        for r in readers:
            _guard(source, r.close)
    return collected.recording(source)


class _Collector:
    """Accumulates the samples of every signal and link while messages stream by."""

    def __init__(self, tmap: TopicMap, section: ExperimentSection) -> None:
        self.tmap = tmap
        self.section = section
        self.samples: dict[tuple[int, str], tuple[list[float], list[float]]] = defaultdict(
            lambda: ([], [])
        )
        self.links: dict[tuple[int, int], tuple[list[int], list[float], list[float]]] = defaultdict(
            lambda: ([], [], [])
        )
        self.by_topic: dict[str, list[tuple[str, Any]]] = defaultdict(list)
        self.clock: list[tuple[float, float]] = []  # (wall [s], platform time [s])
        for i, specs in enumerate(tmap.signals):
            for name, spec in specs.items():
                self.by_topic[spec.topic].append(("signal", (i, name, spec)))
        for link in tmap.links:
            self.by_topic[link.topic].append(("link", link))

    def read(self, reader: Any, owner: int | None) -> None:
        conns = [c for c in reader.connections if c.topic in self.by_topic]
        for conn, stamp_ns, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            log_t = stamp_ns * 1e-9
            for kind, item in self.by_topic[conn.topic]:
                if kind == "signal":
                    i, name, spec = item
                    t = self._stamp(msg, spec.stamp, log_t)
                    y = extract(msg, spec.field, conn.topic)
                    ts, ys = self.samples[(i, name)]
                    ts.append(t)
                    ys.append(y)
                    if self.tmap.platform_time and hasattr(msg, "stamp_ns"):
                        self.clock.append((float(msg.stamp_ns) * 1e-9, t))
                else:
                    sender = (
                        item.sender
                        if item.sender is not None
                        else int(extract(msg, item.sender_field or "", conn.topic))
                    )
                    if sender == item.receiver or (item.owner_only and owner != item.receiver):
                        continue  # its own message, or what another vehicle received
                    seqs, sent, received = self.links[(sender, item.receiver)]
                    seqs.append(int(extract(msg, item.seq, conn.topic)))
                    sent.append(_seconds(field_value(msg, item.stamp, conn.topic), item.stamp))
                    received.append(log_t)

    def _stamp(self, msg: Any, stamp: str | None, log_t: float) -> float:
        if stamp is not None:
            return _seconds(field_value(msg, stamp, "stamp"), stamp)
        header = getattr(msg, "header", None)
        if self.section.stamps == "header" and header is not None:
            return _seconds(header.stamp, "header.stamp")
        return log_t

    def _platform_clock(self) -> Callable[[list[float]], np.ndarray]:
        """Wall-clock stamps [s] -> platform time [s]: the line through the own messages'
        (stamp_ns, t) pairs (platform time = (wall - t0) * time_scale); identity if none."""
        pairs = np.array(self.clock)
        if not self.tmap.platform_time or pairs.shape[0] < 2 or np.ptp(pairs[:, 0]) <= 0:
            return lambda x: np.asarray(x, dtype=np.float64)
        w0 = float(pairs[0, 0])
        slope, icpt = np.polyfit(pairs[:, 0] - w0, pairs[:, 1], 1)
        return lambda x: (np.asarray(x, dtype=np.float64) - w0) * slope + icpt

    def recording(self, source: str) -> Recording:
        tracks = []
        for i in range(self.tmap.n):
            sigs = {
                name: Series.build(*self.samples[(i, name)])
                for name in SIGNALS
                if (i, name) in self.samples
            }
            tracks.append(VehicleTrack(i, sigs))
        to_platform = self._platform_clock()
        links = {
            key: LinkTrack.build(key[0], key[1], seq, to_platform(sent), to_platform(recv))
            for key, (seq, sent, recv) in sorted(self.links.items())
            if key[0] < self.tmap.n
        }
        notes: tuple[str, ...] = ()
        if self.tmap.preset == "platoonlab" and links:
            notes = (
                "platoonlab launch records beacons as they arrive, before its emulated [comms]"
                " delay and loss: the V2V figures are the network's own",
            )
        return Recording(tuple(tracks), links, self.tmap.command_kind, source, notes)


# --------------------------------------------------------------------------- fields
def field_value(msg: Any, path: str, where: str) -> Any:
    """``msg.a.b[2].c`` for ``path = "a.b[2].c"``; InputError naming the path if absent."""
    node = msg
    for part in path.split("."):
        name, _, idx = part.partition("[")
        if not hasattr(node, name):
            kind = getattr(msg, "__msgtype__", type(msg).__name__)
            raise InputError(f"{where}: {kind} has no field {path!r}")
        node = getattr(node, name)
        if idx:
            node = node[int(idx.rstrip("]"))]
    return node


def _forward_beam(msg: Any) -> float:
    """The range of a LaserScan straight ahead: the smallest valid range within ±5° of 0."""
    if not hasattr(msg, "ranges"):
        kind = getattr(msg, "__msgtype__", type(msg).__name__)
        raise InputError(f"field 'forward' needs a sensor_msgs/LaserScan, got {kind}")
    ranges = np.asarray(msg.ranges, dtype=np.float64)
    if ranges.size == 0:
        return float("nan")
    angles = msg.angle_min + msg.angle_increment * np.arange(ranges.size)
    wrapped = np.angle(np.exp(1j * angles))
    valid = (ranges >= msg.range_min) & (ranges <= msg.range_max) & np.isfinite(ranges)
    window = valid & (np.abs(wrapped) <= np.deg2rad(5.0))
    return float(ranges[window].min()) if window.any() else float("nan")


DERIVED_FIELDS: dict[str, Callable[[Any], float]] = {"forward": _forward_beam}
"""Registry of computed fields: name -> ``fn(message) -> float`` (``forward``: the front
beam of a sensor_msgs/LaserScan); used when the message has no field of that name."""


def extract(msg: Any, path: str, where: str) -> float:
    """A float from ``msg`` at ``path`` (a dotted field, or a :data:`DERIVED_FIELDS` name)."""
    derive = DERIVED_FIELDS.get(path)
    if derive is not None and not hasattr(msg, path):
        return derive(msg)
    value = field_value(msg, path, where)
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InputError(f"{where}: field {path!r} is not a number") from None


def _seconds(value: Any, name: str) -> float:
    """A time stamp as seconds: a ROS Time (sec, nanosec), '*_ns' nanoseconds, or seconds."""
    if hasattr(value, "sec"):
        nsec = getattr(value, "nanosec", getattr(value, "nsec", 0))
        return float(value.sec) + float(nsec) * 1e-9
    if name.endswith("_ns"):
        return float(value) * 1e-9
    return float(value)


# --------------------------------------------------------------------------- csv
def read_csv(path: Path, section: ExperimentSection, n: int | None) -> Recording:
    """A CSV recording (see the module docstring)."""
    rows = _csv_rows(path, required=("t", "vehicle"))
    samples: dict[tuple[int, str], tuple[list[float], list[float]]] = defaultdict(lambda: ([], []))
    top = -1
    for line, row in rows:
        i = _csv_int(row, "vehicle", path, line)
        top = max(top, i)
        t = _csv_float(row, "t", path, line)
        for name in SIGNALS:
            cell = (row.get(name) or "").strip()
            if cell:
                ts, ys = samples[(i, name)]
                ts.append(t)
                ys.append(_csv_float(row, name, path, line))
    count = n if n is not None else top + 1
    if count <= 0:
        raise InputError(f"{path}: no samples")
    tracks = tuple(
        VehicleTrack(
            i, {nm: Series.build(*samples[(i, nm)]) for nm in SIGNALS if (i, nm) in samples}
        )
        for i in range(count)
    )
    links: dict[tuple[int, int], LinkTrack] = {}
    link_path = path.with_name(f"{path.stem}_links.csv")
    if link_path.is_file():
        cols: dict[tuple[int, int], tuple[list[int], list[float], list[float]]] = defaultdict(
            lambda: ([], [], [])
        )
        for line, row in _csv_rows(link_path, ("sender", "receiver", "seq", "sent", "received")):
            key = (
                _csv_int(row, "sender", link_path, line),
                _csv_int(row, "receiver", link_path, line),
            )
            seqs, sent, recv = cols[key]
            seqs.append(_csv_int(row, "seq", link_path, line))
            sent.append(_csv_float(row, "sent", link_path, line))
            recv.append(_csv_float(row, "received", link_path, line))
        links = {k: LinkTrack.build(k[0], k[1], *v) for k, v in sorted(cols.items())}
    kind = section.command_kind or "acceleration"
    return Recording(tracks, links, kind, str(path))


def _csv_rows(path: Path, required: Sequence[str]) -> Iterator[tuple[int, dict[str, str]]]:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read: {exc}") from None
    reader = csv.DictReader(text.splitlines())
    fields = [f.strip() for f in reader.fieldnames or []]
    missing = [c for c in required if c not in fields]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)} (has {fields})")
    for k, row in enumerate(reader, start=2):
        yield k, {(key or "").strip(): val for key, val in row.items()}


def _csv_float(row: dict[str, str], name: str, path: Path, line: int) -> float:
    try:
        return float(row[name])
    except (TypeError, ValueError):
        raise InputError(f"{path}:{line}: {name} must be a number, got {row[name]!r}") from None


def _csv_int(row: dict[str, str], name: str, path: Path, line: int) -> int:
    value = _csv_float(row, name, path, line)
    if not value.is_integer() or value < 0:
        raise InputError(f"{path}:{line}: {name} must be an index >= 0, got {row[name]!r}")
    return int(value)
