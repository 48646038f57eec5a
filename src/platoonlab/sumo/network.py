"""Road networks: a straight road from SUMO's ``netgenerate``, or a user's ``.net.xml``.

A network is checked here, in Python, before SUMO sees it: libsumo aborts the whole
process on a malformed network file instead of raising, so a bad file or an unknown route
must be caught first and reported as one :class:`~platoonlab.errors.InputError` line.
"""

from __future__ import annotations

import itertools
import subprocess
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from platoonlab.errors import InputError, SimulationError
from platoonlab.sumo.backend import binary, first_error_line

ROAD_EDGE = "A0B0"
"""The forward edge of :func:`straight_road` (netgenerate's grid naming: node A0 to B0)."""


@dataclass(frozen=True)
class Network:
    """A checked network: its file, the platoon's route (edge ids, in order), the number of
    lanes of the first edge and the length of the route [m]."""

    file: Path
    route: tuple[str, ...]
    lanes: int
    length: float


def straight_road(directory: Path, length: float, lanes: int = 1, speed: float = 100.0) -> Network:
    """Generate a straight road of ``length`` [m] with ``lanes`` lanes and speed limit
    ``speed`` [m/s] in ``directory`` with ``netgenerate`` (a 2 x 1 grid: one edge each way)."""
    out = directory / "road.net.xml"
    cmd = [
        str(binary("netgenerate")),
        "--grid",
        "--grid.x-number", "2",
        "--grid.y-number", "1",
        "--grid.x-length", f"{length:.3f}",
        "--default.lanenumber", str(lanes),
        "--default.speed", f"{speed:.3f}",
        "--no-turnarounds", "true",
        "--output-file", str(out),
    ]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0 or not out.is_file():
        raise SimulationError(f"netgenerate failed: {first_error_line(Exception(done.stderr))}")
    return load_network(out, (ROAD_EDGE,))


def load_network(file: Path, route: Sequence[str] | None = None) -> Network:
    """Check a SUMO network file and the route (edge ids) the platoon drives on.

    ``route`` defaults to the first non-internal edge. Raises :class:`InputError` naming the
    file and what is wrong: missing, not XML, not a SUMO network, no edges, an unknown edge
    or two consecutive edges without a connection.
    """
    if not file.is_file():
        raise InputError(f"{file}: no such network file")
    try:
        root = ET.parse(file).getroot()
    except ET.ParseError as exc:
        raise InputError(f"{file}: not a valid network file (XML: {exc})") from None
    if root.tag != "net":
        raise InputError(f"{file}: not a SUMO network (root element <{root.tag}>, need <net>)")
    edges: dict[str, ET.Element] = {
        e.get("id", ""): e for e in root.iter("edge") if e.get("function") != "internal"
    }
    if not edges:
        raise InputError(f"{file}: the network has no edges")
    chosen = tuple(route) if route else (next(iter(edges)),)
    for edge in chosen:
        if edge not in edges:
            raise InputError(
                f"{file}: unknown edge {edge!r} in the route (edges: {', '.join(sorted(edges)[:8])}"
                f"{', ...' if len(edges) > 8 else ''})"
            )
    links = {(c.get("from"), c.get("to")) for c in root.iter("connection")}
    for a, b in itertools.pairwise(chosen):
        if (a, b) not in links:
            raise InputError(f"{file}: route edges {a!r} -> {b!r} are not connected")
    length = 0.0
    for edge in chosen:
        lanes = edges[edge].findall("lane")
        if not lanes:
            raise InputError(f"{file}: edge {edge!r} has no lanes")
        length += float(lanes[0].get("length", "0"))
    return Network(
        file=file.resolve(),
        route=chosen,
        lanes=len(edges[chosen[0]].findall("lane")),
        length=length,
    )
