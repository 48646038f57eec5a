"""The SUMO route file of a co-simulation: one vType per platoon vehicle, the route."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

ROUTE_ID = "platoon_route"


def write_routes(path: Path, vtypes: Sequence[dict[str, str]], edges: Sequence[str]) -> Path:
    """Write ``<routes>`` with the ``vtypes`` and the route ``edges`` to ``path``."""
    root = ET.Element("routes")
    for attrs in vtypes:
        ET.SubElement(root, "vType", attrs)
    ET.SubElement(root, "route", {"id": ROUTE_ID, "edges": " ".join(edges)})
    ET.ElementTree(root).write(path, encoding="unicode", xml_declaration=False)
    return path
