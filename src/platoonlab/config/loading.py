"""Reading and validating a config: TOML text or file -> :class:`~platoonlab.config.model.Config`.

:func:`parse` validates in this order, and the first failure is the one reported: no
``inf``/``nan`` anywhere; every table's schema; the controller's and fallback's gains (their
``Params`` models, bounded by :data:`platoonlab.bounds.GAIN_MAX`); the ``[[vehicles]]``
indices; then the rules that span tables (rates against ``sim.dt``, per-link overrides on
links of the topology, initial positions in order, trajectory files that exist).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from platoonlab import topology as topo
from platoonlab.config.errors import format_validation
from platoonlab.config.leader import TrajectorySegment
from platoonlab.config.model import Config, RawConfig, VehicleParams
from platoonlab.config.numbers import check_finite, check_gain_magnitudes
from platoonlab.config.vehicle import VehicleOverride
from platoonlab.control import registry
from platoonlab.errors import ConfigError


def _gains(cls: Any, data: Mapping[str, Any], prefix: str) -> BaseModel:
    try:
        gains: BaseModel = cls.Params.model_validate(dict(data))
    except ValidationError as exc:
        raise format_validation(exc, prefix) from None
    check_gain_magnitudes(gains, prefix)
    return gains


def parse(data: Mapping[str, Any], source: Path | None = None) -> Config:
    """Validate a config document (the dict TOML gives) into a :class:`Config`."""
    check_finite(data)
    base_dir = source.parent if source is not None else None
    try:
        raw = RawConfig.model_validate(dict(data), context={"base_dir": base_dir})
    except ValidationError as exc:
        raise format_validation(exc) from None
    topology = raw.platoon.build(base_dir)
    n = raw.platoon.vehicles

    ctrl_cls = registry.lookup(raw.controller.kind, base_dir)
    extra = dict(raw.controller.model_extra or {})
    base_gains = _gains(ctrl_cls, extra, "controller")
    fb_cls = registry.lookup(raw.fallback.kind, base_dir, field="fallback.kind")
    fb_gains = _gains(fb_cls, dict(raw.fallback.model_extra or {}), "fallback")

    overrides: dict[int, tuple[int, VehicleOverride]] = {}
    for k, entry in enumerate(raw.vehicles):
        where = f"vehicles[{k}].index"
        if entry.index >= n:
            raise ConfigError(f"{where}: must be < platoon.vehicles ({n}), got {entry.index}")
        if entry.index in overrides:
            raise ConfigError(f"{where}: vehicle {entry.index} is given twice")
        overrides[entry.index] = (k, entry)

    vehicles = []
    for i in range(n):
        k, ov = overrides.get(i, (-1, None))
        gains = base_gains
        if ov is not None and ov.model_extra:
            gains = _gains(ctrl_cls, {**extra, **ov.model_extra}, f"vehicles[{k}]")
        vehicles.append(
            VehicleParams(
                index=i,
                tau=ov.tau if ov is not None and ov.tau is not None else raw.vehicle.tau,
                length=ov.length
                if ov is not None and ov.length is not None
                else raw.vehicle.length,
                headway=ov.headway
                if ov is not None and ov.headway is not None
                else raw.spacing.headway,
                standstill=ov.standstill
                if ov is not None and ov.standstill is not None
                else raw.spacing.standstill,
                gains=gains,
                accel_limits=raw.vehicle.accel_limits,
                max_speed=raw.vehicle.max_speed,
                allow_reverse=raw.vehicle.allow_reverse,
            )
        )

    _check_rates(raw)
    _check_links(raw, topology)
    _check_initial(raw)
    for k, seg in enumerate(raw.leader.segments):
        if isinstance(seg, TrajectorySegment):
            path = Path(seg.file)
            if not path.is_absolute() and base_dir is not None:
                path = base_dir / path
            if not path.is_file():
                raise ConfigError(f"leader.segments[{k}].file: no such file {str(path)!r}")
    return Config(
        raw=raw,
        topology=topology,
        vehicles=tuple(vehicles),
        controller_cls=ctrl_cls,
        fallback_cls=fb_cls,
        fallback_gains=fb_gains,
        source=source,
    )


def _check_rates(raw: RawConfig) -> None:
    limit = 1.0 / raw.sim.dt
    rates = {
        "controller.rate": raw.controller.rate,
        "lowlevel.rate": raw.lowlevel.rate if raw.controller.rate is not None else None,
        "comms.rate": raw.comms.rate,
    }
    rates.update({f"comms.links[{k}].rate": ln.rate for k, ln in enumerate(raw.comms.links)})
    for name, rate in rates.items():
        if rate is not None and rate > limit * (1 + 1e-9):
            raise ConfigError(f"{name}: must be <= 1/sim.dt ({limit:g} Hz), got {rate:g}")
    if raw.controller.rate is not None and raw.controller.rate > raw.lowlevel.rate:
        raise ConfigError(
            f"controller.rate: must be <= lowlevel.rate ({raw.lowlevel.rate:g} Hz),"
            f" got {raw.controller.rate:g}"
        )


def _check_links(raw: RawConfig, topology: topo.Topology) -> None:
    links = set(topology.links())
    for k, link in enumerate(raw.comms.links):
        if (link.sender, link.receiver) not in links:
            raise ConfigError(
                f"comms.links[{k}]: {link.sender} -> {link.receiver} is not a link of the topology"
            )


def _check_initial(raw: RawConfig) -> None:
    init = raw.sim.initial
    if init is None:
        return
    n = raw.platoon.vehicles
    for name in ("positions", "speeds"):
        values = getattr(init, name)
        if values is None:
            continue
        if len(values) != n:
            raise ConfigError(f"sim.initial.{name}: needs {n} values, got {len(values)}")
        if not all(math.isfinite(x) for x in values):
            raise ConfigError(f"sim.initial.{name}: values must be finite")
    if init.positions is not None:
        p = init.positions
        for i in range(1, n):
            if p[i] >= p[i - 1]:
                raise ConfigError(
                    f"sim.initial.positions: vehicle {i} must be behind vehicle {i - 1}"
                    f" ({p[i]} >= {p[i - 1]})"
                )


def decode(text: str, source: Path | None = None) -> dict[str, Any]:
    """TOML text as the document dict; :class:`ConfigError` if empty or not TOML."""
    where = f"{source}: " if source is not None else ""
    if not text.strip():
        raise ConfigError(f"{where}the config is empty")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}not valid TOML: {exc}") from None


def read_text(path: Path) -> str:
    """The text of a config file; :class:`ConfigError` saying why it cannot be read."""
    if path.is_dir():
        raise ConfigError(f"{path}: is a directory, not a config file (give a .toml file)")
    if not path.exists():
        raise ConfigError(f"{path}: no such config file")
    if not path.is_file():
        raise ConfigError(f"{path}: not a regular file")
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{path}: not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start})"
        ) from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from None


def read_document(path: str | Path) -> dict[str, Any]:
    """A TOML file as its document dict, not yet validated (read as :func:`load_config`)."""
    p = Path(path)
    return decode(read_text(p), source=p.resolve())


def loads(text: str, source: Path | None = None) -> Config:
    """Parse TOML text into a :class:`Config`."""
    return parse(decode(text, source), source=source)


def load_config(path: str | Path) -> Config:
    """Read and validate a TOML config file."""
    p = Path(path)
    return loads(read_text(p), source=p.resolve())
