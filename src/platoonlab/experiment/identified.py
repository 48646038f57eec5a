"""An identified platoon as a config document: TOML text that :func:`platoonlab.loads` takes.

The identified values replace those of a base config (``identify --config BASE``) or, with
no base, of the paper's experiment (table ``two_pf_parameters``: gains kp, kv, ka =
0.1, 0.61, 0.41, h = 0.78 s, d = 0.6 m; the topology then comes from the recorded links):

- ``vehicle.tau`` the inverse-variance weighted mean lag, ``[[vehicles]] tau`` each vehicle's;
- ``comms.delay`` the mean realised V2V delay, ``comms.jitter`` normal with its std,
  ``comms.loss`` the pooled loss, ``[[comms.links]]`` each link's mean delay and loss;
- ``sensors.*_noise`` the median sensor noise over the vehicles;
- (``platoonlab identify -o``) the recorded leader as a ``trajectory`` segment in
  ``<name>_leader.csv`` next to the config, with the run's duration and initial state, so
  that ``simulate`` of the identified config replays the recorded run.

The schema has no place for uncertainties, so they (and everything else found: delay
quantiles, reordering, clock offsets) are written as TOML comments at the top.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from platoonlab.config import Config, loads, set_path
from platoonlab.errors import ConfigError, InputError
from platoonlab.experiment.identify import Identification
from platoonlab.redact import redact

PAPER_BASE: dict[str, Any] = {
    "platoon": {"vehicles": 4, "topology": "mpf", "predecessors": 2},
    "vehicle": {"tau": 0.9, "length": 0.0},
    "spacing": {"policy": "cth", "headway": 0.78, "standstill": 0.6},
    "controller": {"kind": "linear", "kp": 0.1, "kv": 0.61, "ka": 0.41},
    "comms": {"delay": 0.05},
    "sim": {"duration": 60.0, "dt": 0.01},
}
"""The paper's experiment (table ``two_pf_parameters``): the base when none is given."""

JITTER_MIN = 1e-4
"""Delay std below which no jitter is written [s]."""


def _platoon_from_links(ident: Identification) -> dict[str, Any]:
    n = ident.n
    nbrs: dict[int, list[int]] = {i: [] for i in range(1, n)}
    for ln in ident.links:
        if 0 < ln.receiver < n and ln.sender < n:
            nbrs[ln.receiver].append(ln.sender)
    if not all(nbrs.values()):
        return {"vehicles": n, "topology": "pf"}
    r = max(len(v) for v in nbrs.values())
    if all(sorted(v) == list(range(i - min(r, i), i)) for i, v in nbrs.items()):
        return (
            {"vehicles": n, "topology": "pf"}
            if r == 1
            else {
                "vehicles": n,
                "topology": "mpf",
                "predecessors": r,
            }
        )
    return {
        "vehicles": n,
        "topology": "explicit",
        "neighbors": {str(i): sorted(v) for i, v in nbrs.items()},
    }


def document(
    ident: Identification, base: Config | None = None, duration: float | None = None
) -> dict[str, Any]:
    """The config document (a dict as TOML gives it) with the identified values."""
    if base is not None:
        if base.n != ident.n:
            raise InputError(f"the recording has {ident.n} vehicles, the base config {base.n}")
        doc: dict[str, Any] = redact(base.to_dict(), drop=True)  # to load again: no key
        for seg in doc.get("leader", {}).get("segments", []):
            if "file" in seg and not Path(seg["file"]).is_absolute():
                seg["file"] = str(base.base_dir / seg["file"])  # valid wherever we write
    else:
        doc = json.loads(json.dumps(PAPER_BASE))
        doc["platoon"] = _platoon_from_links(ident)
        if duration is not None and duration > doc["sim"]["duration"]:
            doc["sim"]["duration"] = float(round(duration, 3))
    fitted = [e for e in ident.taus if e.excited and math.isfinite(e.tau)]
    if fitted:
        doc["vehicle"]["tau"] = _r(ident.tau())
        overrides = {int(v["index"]): v for v in doc.get("vehicles", [])}
        for e in fitted:
            overrides.setdefault(e.vehicle, {"index": e.vehicle})["tau"] = _r(e.tau)
        doc["vehicles"] = [overrides[i] for i in sorted(overrides)]
    comms = doc.setdefault("comms", {})
    if ident.links:
        mean, std = ident.pooled_delay()
        comms["delay"] = _r(max(mean, 0.0))
        if std > JITTER_MIN:
            comms["jitter"] = {"dist": "normal", "std": _r(std)}
        else:
            comms.pop("jitter", None)
        comms["loss"] = _r(min(ident.pooled_loss(), 0.999))
        comms["links"] = [
            {
                "from": ln.sender,
                "to": ln.receiver,
                "delay": _r(max(ln.delay_mean, 0.0)),
                "loss": _r(min(ln.loss, 0.999)),
            }
            for ln in ident.links
        ]
    noise = {
        "gap_noise": [nz.gap for nz in ident.noise],
        "speed_noise": [nz.speed for nz in ident.noise],
        "accel_noise": [nz.accel for nz in ident.noise],
    }
    sensors = doc.setdefault("sensors", {})
    for key, values in noise.items():
        finite = [x for x in values if math.isfinite(x)]
        if finite:
            sensors[key] = _r(float(np.median(finite)))
    return doc


def _r(x: float) -> float:
    """Rounded to 6 significant digits (what the data can tell)."""
    return float(f"{x:.6g}")


def _binomial(p: float, n: int) -> float:
    """Standard error of a rate ``p`` estimated from ``n`` trials."""
    return math.sqrt(p * (1 - p) / n) if n > 0 else float("nan")


def comments(ident: Identification) -> list[str]:
    """The uncertainties and everything else found, as comment lines (without ``#``)."""
    out = [f"identified by platoonlab identify from {ident.source}"]
    out.append("tau per vehicle [s] (fit of tau a' + a = u, eq. vehicel_model; ± standard error):")
    for e in ident.taus:
        if e.excited and math.isfinite(e.tau):
            out.append(
                f"  vehicle {e.vehicle}: {e.tau:.4f} ± {e.stderr:.4f}"
                f" (speed residual {e.rmse:.4g} m/s, {e.samples} samples)"
            )
        else:
            out.append(f"  vehicle {e.vehicle}: not identifiable (no varying command)")
    if ident.links:
        mean, std = ident.pooled_delay()
        count = sum(ln.received for ln in ident.links)
        expected = sum(ln.expected for ln in ident.links)
        loss = ident.pooled_loss()
        out.append(
            f"V2V delay [s]: mean {mean:.4f} ± {std / math.sqrt(count):.4f}, std {std:.4f};"
            f" loss {loss:.4f} ± {_binomial(loss, expected):.4f}"
            " (± standard errors: std/sqrt(n), sqrt(p(1-p)/n))"
        )
        for ln in ident.links:
            out.append(
                f"  {ln.sender} -> {ln.receiver}: delay min {ln.delay_min:.4f} median"
                f" {ln.delay_median:.4f} mean {ln.delay_mean:.4f}"
                f" ± {ln.delay_std / math.sqrt(ln.received):.4f} p95 {ln.delay_p95:.4f}"
                f" max {ln.delay_max:.4f}; received {ln.received}, lost {ln.lost}"
                f" ({ln.loss:.4f} ± {_binomial(ln.loss, ln.expected):.4f}), reordered"
                f" {ln.reordered}, duplicates {ln.duplicates}"
            )
    else:
        out.append("V2V: no link messages recorded; comms kept from the base")
    out.append("sensor noise std per vehicle (range [m], speed [m/s], accel [m/s^2]):")
    for nz in ident.noise:
        cells = ", ".join(
            f"{x:.4g}" if math.isfinite(x) else "none" for x in (nz.gap, nz.speed, nz.accel)
        )
        out.append(f"  vehicle {nz.vehicle}: {cells}")
    pairs = zip(ident.offsets.offsets, ident.offsets.methods, strict=True)
    out.append("clock offsets [s]: " + ", ".join(f"{x:+.4f} ({m})" for x, m in pairs))
    out.extend(f"note: {x}" for x in ident.notes)
    return out


# --------------------------------------------------------------------------- TOML
def _key(k: str) -> str:
    bare = k.replace("_", "").replace("-", "").isalnum() and k.isascii()
    return k if bare else json.dumps(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ConfigError(f"cannot write the non-finite number {v} to TOML")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise ConfigError(f"cannot write {type(v).__name__} to TOML")


def _is_tables(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _emit(path: list[str], table: dict[str, Any], lines: list[str], header: str | None) -> None:
    scalars = [(k, v) for k, v in table.items() if not isinstance(v, dict) and not _is_tables(v)]
    subtables = [(k, v) for k, v in table.items() if isinstance(v, dict)]
    arrays = [(k, v) for k, v in table.items() if _is_tables(v)]
    if header is not None and (scalars or not (subtables or arrays)):
        lines.extend(["", header])
    lines.extend(f"{_key(k)} = {_value(v)}" for k, v in scalars)
    for k, v in subtables:
        sub = [*path, k]
        _emit(sub, v, lines, "[" + ".".join(_key(p) for p in sub) + "]")
    for k, items in arrays:
        name = ".".join(_key(p) for p in [*path, k])
        for item in items:
            lines.extend(["", f"[[{name}]]"])
            # Tables inside an array-of-tables entry are written inline.
            lines.extend(f"{_key(x)} = {_value(y)}" for x, y in item.items())


def dumps(doc: dict[str, Any], header: list[str] | None = None) -> str:
    """TOML text of a config document, ``header`` lines as comments on top."""
    lines = [f"# {h}".rstrip() for h in header or []]
    _emit([], doc, lines, None)
    return "\n".join(lines).lstrip("\n") + "\n"


def render(
    ident: Identification,
    base: Config | None = None,
    duration: float | None = None,
    updates: Mapping[str, Any] | None = None,
) -> str:
    """The identified config as TOML, dotted ``updates`` applied last (e.g. the recorded
    leader from :func:`platoonlab.experiment.compare.replay`); not validated."""
    doc = document(ident, base, duration)
    for path, value in (updates or {}).items():
        set_path(doc, path, value)
    return dumps(doc, comments(ident))


def to_toml(
    ident: Identification,
    base: Config | None = None,
    duration: float | None = None,
    updates: Mapping[str, Any] | None = None,
) -> str:
    """:func:`render`, checked to load with :func:`platoonlab.loads`."""
    text = render(ident, base, duration, updates)
    loads(text)  # never hand out a config that does not load
    return text
