"""Ground control station: the platoon live (or replayed from a bag) in a browser.

The page (``static/``: plain HTML, CSS and JavaScript, no CDN) shows the platoon as a strip
to scale, rolling plots of speed, acceleration and spacing error, the V2V link table with
alarms, and the commands (start, stop, e-stop, recording, gains). The server
(:mod:`~platoonlab.gcs.app`, FastAPI + WebSocket push) serves one
:class:`~platoonlab.gcs.source.SnapshotSource`:

- :class:`~platoonlab.gcs.live.LiveSource` over the runtime's GCS backend (commands signed
  with the platoon's HMAC key), started next to a platform by
  :func:`~platoonlab.gcs.live.serve_backend`;
- :class:`~platoonlab.gcs.replay.ReplaySource` over a recorded bag (pause, speed, seek).

Every server has its own access token, printed with the page's address
(``http://127.0.0.1:8765/#token=...``); :mod:`~platoonlab.gcs.access` says what it protects
and :mod:`~platoonlab.gcs.guard` enforces it with the Host, Origin and body-size checks.
``platoonlab gcs`` (:mod:`platoonlab.commands.gcs`) is the command line.
"""

from __future__ import annotations

from platoonlab.gcs.snapshot import Alarm, LinkView, Snapshot, Thresholds, VehicleView
from platoonlab.gcs.source import Command, SnapshotSource, parse

__all__ = [
    "Alarm",
    "Command",
    "LinkView",
    "Snapshot",
    "SnapshotSource",
    "Thresholds",
    "VehicleView",
    "parse",
]
