"""Stability maps: exact string- and internal-stability verdicts over a grid of two parameters.

``map --criterion error|position|paper|all`` (:mod:`platoonlab.analysis.criteria`; the
default is ``analyze``'s, ``error``) names the string-stability criterion the map shades;
every other criterion is computed too (its relative margin ``1 - norm/bound`` at every
point) and drawn as its boundary, so the criteria stay visible side by side. A point's
verdict under a criterion is ``analyze``'s verdict of the config at that point.

For a homogeneous MPF platoon of the linear law (every follower with the same tau, h and
gains) the grid is evaluated in closed form, vectorised
(:mod:`platoonlab.analysis.map_grid`): internal stability of every distinct ``r_i``
(:func:`platoonlab.analysis.margins.loop_stability`), every ratio norm of the platoon
(:mod:`platoonlab.analysis.mpf_batch`), and the region where the paper's sufficient
conditions hold (Theorem 1 with its delay bound and Theorem 2 with h >= h_min, eqs.
``internal_stability_conditions``, ``internal_stability_specification``,
``string_stability_conditions``, ``hmin_criteria``).

A rate or loss axis (``comms.rate``, ``controller.rate``, ``lowlevel.rate``,
``comms.loss``) maps the sampled loop instead (:mod:`platoonlab.analysis.map_sampled`):
``analyze``'s sampled verdicts at every point and, with a loss axis, its mean-square ones.

Any other platoon (heterogeneous vehicles, other topologies, another law through its
linearisation) is evaluated point by point with the general interconnection analysis
(:func:`platoonlab.analysis.analyze`), which is exact too but much slower. A law other than
the paper's has no ``H_l``: the ``paper`` criterion does not apply to it.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from platoonlab import bounds
from platoonlab.analysis import conditions as cond
from platoonlab.analysis.criteria import DEFAULT, DEFINITIONS, StringCriterion
from platoonlab.analysis.laws import paper_law, require_linearization
from platoonlab.analysis.map_grid import STRING_TOL, Progress, closed_form, point_wise
from platoonlab.analysis.map_sampled import check_sampled_grid, is_sampled, sampled_grid
from platoonlab.analysis.params import loop_params
from platoonlab.config import Config
from platoonlab.errors import ConfigError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

AXES: dict[str, str] = {
    "controller.kp": "kp",
    "controller.kv": "kv",
    "controller.ka": "ka",
    "spacing.headway": "h",
    "comms.delay": "delay",
    "vehicle.tau": "tau",
    "comms.rate": "f_comms",
    "controller.rate": "f_ctrl",
    "lowlevel.rate": "f_ll",
    "comms.loss": "loss",
}
"""Map axes (dotted config paths) -> the loop parameter they set."""

UNITS = {
    "kp": "1/s²", "kv": "1/s", "ka": "–", "h": "s", "delay": "s", "tau": "s",
    "f_comms": "Hz", "f_ctrl": "Hz", "f_ll": "Hz", "loss": "–",
}  # fmt: skip


@dataclass(frozen=True)
class Axis:
    """One axis of a map: a dotted config path and its values."""

    path: str
    values: FloatArray

    @property
    def symbol(self) -> str:
        return AXES[self.path]

    @property
    def label(self) -> str:
        return f"{self.path} [{UNITS[self.symbol]}]"


_SPEC = re.compile(r"^(?P<path>[\w.\[\]]+)=(?P<start>[^:]+):(?P<stop>[^:]+):(?P<num>\d+)$")


def parse_axis(text: str, option: str = "--x") -> Axis:
    """Parse ``controller.kp=0:0.5:101`` (path = start:stop:num, inclusive linspace)."""
    m = _SPEC.match(text.strip())
    if m is None:
        raise ConfigError(f"{option}: expected PATH=START:STOP:NUM, got {text!r}")
    path = m["path"]
    if path not in AXES:
        raise ConfigError(f"{option}: cannot map {path!r} (known: {', '.join(AXES)})")
    try:
        start, stop = float(m["start"]), float(m["stop"])
    except ValueError:
        raise ConfigError(f"{option}: START and STOP must be numbers, got {text!r}") from None
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise ConfigError(f"{option}: START and STOP must be finite, got {text!r}")
    num = int(m["num"])
    if num < 2:
        raise ConfigError(f"{option}: NUM must be >= 2, got {num}")
    if num > bounds.MAP_POINTS_MAX:
        raise ConfigError(
            f"{option}: NUM must be <= {bounds.MAP_POINTS_MAX} (the whole grid is limited to"
            f" {bounds.MAP_POINTS_MAX} points), got {num}"
        )
    if not start < stop:
        raise ConfigError(f"{option}: START must be < STOP, got {start} and {stop}")
    return Axis(path=path, values=np.linspace(start, stop, num))


@dataclass(frozen=True)
class StabilityMap:
    """Exact verdicts over ``x`` × ``y`` (arrays of shape ``(len(y), len(x))``).

    ``string_margin`` is the shaded criterion's relative margin ``1 - norm/bound``
    (:mod:`platoonlab.analysis.criteria`), ``margins`` every criterion's (``error``,
    ``position``, ``paper``, ``all``; for the whole platoon, as ``analyze``); NaN where
    internally unstable (or, for ``paper``, where it does not apply).
    """

    x: Axis
    y: Axis
    internally_stable: BoolArray  # every loop of the vehicles ``r`` covers
    string_margin: FloatArray  # the criterion's relative margin, NaN where unstable [-]
    margins: dict[str, FloatArray]  # every criterion's relative margin [-]
    delay_margin: FloatArray  # exact delay margin [s]
    sufficient: BoolArray  # Theorem 1 (+ delay bound) and Theorem 2 (+ h_min) hold
    method: str  # "closed-form" or "interconnection"
    r: tuple[int, ...]  # the r_i the shading covers
    config: Config = field(repr=False)
    criterion: StringCriterion = DEFAULT
    spectral_radius: FloatArray | None = None  # sampled maps: ρ per hyperperiod [-]
    ms_radius: FloatArray | None = None  # loss axis: ρ₂ [-]
    ms_stable: BoolArray | None = None  # loss axis: ρ₂ < 1
    ms_string_stable: BoolArray | None = None  # loss axis: every MS spacing gain <= 1

    @property
    def string_stable(self) -> BoolArray:
        """Where the shaded criterion holds (and the platoon is internally stable)."""
        return self._holds(self.string_margin)

    def holds(self, criterion: StringCriterion) -> BoolArray:
        """Where ``criterion`` holds, with ``analyze``'s definition (the whole platoon)."""
        return self._holds(self.margins[criterion.value])

    def _holds(self, margin: FloatArray) -> BoolArray:
        ok = np.nan_to_num(margin, nan=-1.0, posinf=1.0) >= -STRING_TOL
        out: BoolArray = self.internally_stable & ok
        return out

    @property
    def applicable(self) -> tuple[StringCriterion, ...]:
        """The criteria that apply somewhere on the map (``paper`` needs the paper's law)."""
        if self.spectral_radius is not None:  # sampled: no H_l, so neither paper nor all
            return (StringCriterion.ERROR, StringCriterion.POSITION)
        return tuple(
            c for c in StringCriterion if c is not StringCriterion.PAPER or paper_law(self.config)
        )

    def h_min_curve(self) -> tuple[FloatArray, FloatArray] | None:
        """For a headway × delay map: the h_min(Δ) curve (eq. ``hmin_criteria``) to draw."""
        syms = {self.x.symbol, self.y.symbol}
        if syms != {"h", "delay"}:
            return None
        p = loop_params(self.config, self.config.n - 1)
        delays = self.x.values if self.x.symbol == "delay" else self.y.values
        h = cond.h_min(p.tau, p.ka, delays, p.r)  # type: ignore[arg-type]
        return np.asarray(delays, dtype=np.float64), np.asarray(h, dtype=np.float64)

    def to_dict(self) -> dict[str, Any]:
        return {**self._common_dict(), **self._sampled_dict()}

    def _sampled_dict(self) -> dict[str, Any]:
        """The sampled map's verdicts and their definitions (absent on the other maps)."""
        if self.spectral_radius is None:
            return {}
        out: dict[str, Any] = {
            "spectral_radius": _json_floats(self.spectral_radius),
            "definitions": {
                "internally_stable": "sampled: spectral radius of the followers' monodromy"
                " over one hyperperiod < 1",
                "string_stable": "sampled, criterion error: internally stable and every"
                " sup |E_i/E_(i-1)| <= 1 for 0 < ω <= π/T_H, i >= 2",
            },
        }
        if (
            self.ms_stable is not None
            and self.ms_string_stable is not None
            and self.ms_radius is not None
        ):
            out["second_moment_radius"] = _json_floats(self.ms_radius)
            out["ms_stable"] = self.ms_stable.tolist()
            out["ms_string_stable"] = self.ms_string_stable.tolist()
            out["fraction_ms_stable"] = float(self.ms_stable.mean())
            out["fraction_ms_string_stable"] = float(self.ms_string_stable.mean())
            out["definitions"]["ms_stable"] = (
                "second-moment radius of the jump system under Bernoulli loss with hold < 1"
            )
            out["definitions"]["ms_string_stable"] = (
                "ms stable and every sup sqrt(E|e_i|²/E|e_(i-1)|²) <= 1 below π/T_H, i >= 2"
            )
        return out

    def _common_dict(self) -> dict[str, Any]:
        return {
            "x": {"path": self.x.path, "values": self.x.values.tolist()},
            "y": {"path": self.y.path, "values": self.y.values.tolist()},
            "method": self.method,
            "criterion": self.criterion.value,
            "criterion_definition": DEFINITIONS[self.criterion],
            "margin_definition": "1 - norm/bound, minimised over the ratios the criterion"
            " covers (>= 0 where it holds); null where internally unstable",
            "r": list(self.r),
            "internally_stable": self.internally_stable.tolist(),
            "string_stable": self.string_stable.tolist(),
            "string_margin": _json_floats(self.string_margin),
            "margins": {c.value: _json_floats(self.margins[c.value]) for c in self.applicable},
            "delay_margin": _json_floats(self.delay_margin),
            "sufficient": self.sufficient.tolist(),
            "fraction_string_stable": float(self.string_stable.mean()),
            "fraction_by_criterion": {
                c.value: float(self.holds(c).mean()) for c in self.applicable
            },
            "fraction_sufficient": float(self.sufficient.mean()),
        }

    def plot(self) -> Figure:
        """The map's figure (:mod:`platoonlab.plot.maps`); nothing is written:
        ``platoonlab.plot.save(smap.plot(), path)`` does."""
        if self.spectral_radius is not None:
            from platoonlab.plot.maps_sampled import plot_sampled_map

            return plot_sampled_map(self)
        from platoonlab.plot.maps import plot_map

        return plot_map(self)


def _json_floats(values: FloatArray) -> list[Any]:
    """Nested lists with NaN and inf as null (JSON has neither)."""
    obj = values.astype(object)
    obj[~np.isfinite(values)] = None
    out: list[Any] = obj.tolist()
    return out


def homogeneous_mpf(config: Config) -> bool:
    """True when the closed form applies: linear law, MPF, identical followers."""
    if config.controller.kind != "linear" or not config.topology.is_mpf():
        return False
    followers = config.vehicles[1:]
    first = followers[0]
    return all(
        (v.tau, v.headway, v.gains) == (first.tau, first.headway, first.gains) for v in followers
    )


def check_grid(config: Config, x: Axis, y: Axis) -> str:
    """Refuse, before any work, a grid the map cannot evaluate in bounded time; returns the
    method it will use (``closed-form`` or ``interconnection``).

    Both ends of each axis must be valid values of the config (its bounds apply); the
    closed form takes up to :data:`bounds.MAP_POINTS_MAX` points, the general analysis (one
    exact interconnection analysis per point, cost ~N^2 for small N) up to
    :data:`bounds.MAP_GENERAL_WORK_MAX` points x vehicles^2.
    """
    from platoonlab.analysis.assess import check_size

    require_linearization(config)
    for axis, opt in ((x, "--x"), (y, "--y")):
        for value in (float(axis.values[0]), float(axis.values[-1])):
            try:
                config.replace({axis.path: value})
            except ConfigError as exc:
                raise ConfigError(f"{opt}: {exc}") from None
    points = x.values.size * y.values.size
    if is_sampled((x.path, y.path)):
        if x.path == y.path:
            raise ConfigError(f"--y: must differ from --x, both are {x.path!r}")
        check_sampled_grid(config, {x.path: x.values, y.path: y.values})
        return "sampled"
    if homogeneous_mpf(config):
        if points > bounds.MAP_POINTS_MAX:
            raise ConfigError(
                f"--x, --y: the closed-form map takes at most {bounds.MAP_POINTS_MAX} grid"
                f" points (up to {bounds.MAP_POINTS_MAX * bounds.MAP_SECONDS_PER_POINT / 60:.0f}"
                f" minutes), got {x.values.size} x {y.values.size} = {points}"
            )
        return "closed-form"
    check_size(config)
    limit = max(1, bounds.MAP_GENERAL_WORK_MAX // config.n**2)
    if points > limit:
        raise ConfigError(
            f"--x, --y: this platoon is not homogeneous MPF, so each point is a full exact"
            f" analysis: at most {limit} points for {config.n} vehicles"
            f" ({bounds.MAP_GENERAL_WORK_MAX} / N^2), got {x.values.size} x {y.values.size}"
            f" = {points}"
        )
    return "interconnection"


def stability_map(
    config: Config,
    x: Axis,
    y: Axis,
    *,
    criterion: StringCriterion = DEFAULT,
    every_vehicle: bool = False,
    progress: Progress | None = None,
) -> StabilityMap:
    """The exact stability map of ``config`` over ``x`` × ``y``, shading ``criterion``.

    ``every_vehicle`` matters to the ``paper`` criterion only: by default it covers the
    platoon's design ``r`` (the vehicles with ``r_i = r``, as in the paper's analysis);
    with it, the first followers too, which listen to ``r_i = i < r`` predecessors and need
    a larger headway. The other criteria always cover every follower, as ``analyze``.
    """
    require_linearization(config)
    if x.path == y.path:
        raise ConfigError(f"--y: must differ from --x, both are {x.path!r}")
    if criterion is StringCriterion.PAPER and not paper_law(config):
        raise ConfigError(
            f"--criterion paper: ||H_l||∞ <= 1/r_i is the paper's linear law's criterion;"
            f" controller {config.controller.kind!r} has no H_l (use error, position or all)"
        )
    positive = ("kp", "tau", "f_comms", "f_ctrl", "f_ll")
    if np.any(x.values <= 0) and x.symbol in positive:
        raise ConfigError(f"--x: {x.path} must be > 0 on the whole axis")
    if np.any(y.values <= 0) and y.symbol in positive:
        raise ConfigError(f"--y: {y.path} must be > 0 on the whole axis")
    for axis, opt in ((x, "--x"), (y, "--y")):
        if np.any(axis.values < 0):
            raise ConfigError(f"{opt}: {axis.path} must be >= 0 on the whole axis")
    shape = (y.values.size, x.values.size)
    grid_points = [
        {x.path: float(x.values[ix]), y.path: float(y.values[iy])} for iy, ix in np.ndindex(shape)
    ]
    if is_sampled((x.path, y.path)):
        if criterion not in (StringCriterion.ERROR, StringCriterion.POSITION):
            raise ConfigError(
                f"--criterion {criterion.value}: a rate/loss map shades the sampled criteria"
                " error or position (the paper's ||H_l|| is continuous-time)"
            )
        with_loss = "comms.loss" in (x.path, y.path)
        out = sampled_grid(config, grid_points, shape, with_loss, progress)
        out["string_margin"] = out["margins"][criterion.value]
        return StabilityMap(x=x, y=y, method="sampled", config=config, criterion=criterion, **out)
    if homogeneous_mpf(config):
        xx, yy = np.meshgrid(x.values, y.values)
        grid = {x.symbol: xx, y.symbol: yy}
        out = closed_form(config, grid, criterion, every_vehicle, progress)
        method = "closed-form"
    else:
        out = point_wise(config, grid_points, shape, criterion, progress)
        method = "interconnection"
    return StabilityMap(x=x, y=y, method=method, config=config, criterion=criterion, **out)
