"""Stability maps: exact string- and internal-stability margins over a grid of two parameters.

For a homogeneous MPF platoon of the linear law (every follower with the same tau, h and
gains), each grid point is evaluated in closed form, vectorised over the whole grid:

- internal stability: :func:`platoonlab.analysis.margins.loop_stability` for every distinct
  ``r_i`` of the platoon (``r_i = min(r, i)``);
- the exact string-stability margin ``min_{r_i} (1/r_i - max_l ||H_l||∞)`` (eq.
  ``string_stability_specification`` with the true delay), NaN where the loop is unstable;
- the region where the paper's sufficient conditions hold (Theorem 1 with its delay bound and
  Theorem 2 with h >= h_min, eqs. ``internal_stability_conditions``,
  ``internal_stability_specification``, ``string_stability_conditions``, ``hmin_criteria``).

Any other platoon (heterogeneous vehicles, other topologies) is evaluated point by point with
the general interconnection analysis (:func:`platoonlab.analysis.analyze`), which is exact too
but much slower. A controller other than the paper's law is mapped through its
linearisation; its string margin is the exact spacing-error criterion
``1 - max_i ||E_i/E_(i-1)||∞`` (``criterion = "error"``), as it has no ``H_l``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import numpy.typing as npt

from platoonlab import bounds
from platoonlab.analysis import conditions as cond
from platoonlab.analysis.frequency import hinf_h_l
from platoonlab.analysis.laws import paper_law, require_linearization
from platoonlab.analysis.margins import loop_stability
from platoonlab.analysis.params import LoopParams, loop_params
from platoonlab.analysis.peaks import log_grid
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
}
"""Map axes (dotted config paths) -> the loop parameter they set."""

UNITS = {"kp": "1/s²", "kv": "1/s", "ka": "–", "h": "s", "delay": "s", "tau": "s"}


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
    """Exact margins over ``x`` × ``y`` (arrays of shape ``(len(y), len(x))``)."""

    x: Axis
    y: Axis
    internally_stable: BoolArray
    string_margin: FloatArray  # criterion's margin, NaN where internally unstable [-]
    delay_margin: FloatArray  # exact delay margin [s]
    sufficient: BoolArray  # Theorem 1 (+ delay bound) and Theorem 2 (+ h_min) hold
    method: str  # "closed-form" or "interconnection"
    r: tuple[int, ...]  # the r_i the map covers
    config: Config = field(repr=False)
    criterion: str = "paper"  # "paper": 1/r - max ||H_l||∞; "error": 1 - max ||E_i/E_(i-1)||∞

    @property
    def string_stable(self) -> BoolArray:
        margin = np.nan_to_num(self.string_margin, nan=-1.0)
        out: BoolArray = self.internally_stable & (margin >= -SPEC_TOL)
        return out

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
        return {
            "x": {"path": self.x.path, "values": self.x.values.tolist()},
            "y": {"path": self.y.path, "values": self.y.values.tolist()},
            "method": self.method,
            "criterion": self.criterion,
            "r": list(self.r),
            "internally_stable": self.internally_stable.tolist(),
            "string_margin": _json_floats(self.string_margin),
            "delay_margin": _json_floats(self.delay_margin),
            "sufficient": self.sufficient.tolist(),
            "fraction_string_stable": float(self.string_stable.mean()),
            "fraction_sufficient": float(self.sufficient.mean()),
        }

    def plot(self) -> Figure:
        """The map's figure (:mod:`platoonlab.plot.maps`); nothing is written:
        ``platoonlab.plot.save(smap.plot(), path)`` does."""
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


COARSE_GRID = log_grid(1e-3, 1e2, 30)  # [rad/s]: first pass over the whole map
SPEC_TOL = 1e-9  # ||H_l||∞ <= 1/r + SPEC_TOL counts as meeting the specification


def _hinf_two_pass(
    b: dict[str, FloatArray],
    r: int,
    l: int,  # noqa: E741 - the paper's index l
    own: bool,
    stable: BoolArray,
) -> FloatArray:
    """||H_l||∞ over the map: a coarse grid everywhere, the full grid where it could pass.

    A peak above 1/r found on the coarse grid is a true lower bound of the norm, so those
    points fail the specification whatever a finer grid says; only the points the coarse
    pass lets through are recomputed on the full grid of
    :func:`platoonlab.analysis.frequency.hinf_h_l`, so every verdict is the exact one.
    """
    norm = hinf_h_l(**b, r=r, l=l, delay_own_state=own, grid=COARSE_GRID).norm
    again = stable & (norm <= 1.0 / r + SPEC_TOL)
    if again.any():
        sub = {k: v[again] for k, v in b.items()}
        norm = norm.copy()
        norm[again] = hinf_h_l(**sub, r=r, l=l, delay_own_state=own).norm
    return norm


def _r_values(config: Config, every_vehicle: bool) -> tuple[int, ...]:
    """The distinct r_i of the followers; only the design r (the largest) unless asked."""
    rs = sorted({len(config.topology.predecessors(i)) for i in range(1, config.n)})
    return tuple(rs) if every_vehicle else tuple(rs[-1:])


def _closed_form(
    config: Config, grid: dict[str, FloatArray], every_vehicle: bool
) -> dict[str, Any]:
    base = loop_params(config, config.n - 1)
    values: dict[str, Any] = {
        "tau": base.tau,
        "kp": base.kp,
        "kv": base.kv,
        "ka": base.ka,
        "h": base.h,
        "delay": base.delay,
    }
    values.update(grid)
    shape = np.broadcast_shapes(*(np.shape(v) for v in values.values()))
    b = {k: np.broadcast_to(np.asarray(v, dtype=np.float64), shape) for k, v in values.items()}
    own = config.controller.delay_own_state
    rs = _r_values(config, every_vehicle)
    stable = np.ones(shape, dtype=bool)
    margin = np.full(shape, np.inf)
    dmargin = np.full(shape, np.inf)
    sufficient = np.ones(shape, dtype=bool)
    for r in rs:
        loop = loop_stability(**b, r=r, delay_own_state=own)
        stable &= loop.stable
        dmargin = np.minimum(dmargin, loop.delay_margin)
        worst = np.zeros(shape)
        for l in range(1, r + 1):  # noqa: E741 - the paper's index l
            worst = np.maximum(worst, _hinf_two_pass(b, r, l, own, loop.stable))
        margin = np.minimum(margin, 1.0 / r - worst)
        # The conditions are plain arithmetic, so they evaluate elementwise on arrays.
        params = LoopParams(**cast(dict[str, Any], b), r=r, delay_own_state=own)
        for c in cond.all_conditions(params):
            sufficient &= np.asarray(c.holds, dtype=bool)
    margin = np.where(stable, margin, np.nan)
    return {
        "internally_stable": stable,
        "string_margin": margin,
        "delay_margin": dmargin,
        "sufficient": sufficient,
    }


def _general(
    config: Config, x: Axis, y: Axis, progress: Callable[[int, int], None] | None
) -> dict[str, Any]:
    from platoonlab.analysis import analyze

    paper = paper_law(config)
    shape = (y.values.size, x.values.size)
    stable = np.zeros(shape, dtype=bool)
    margin = np.full(shape, np.nan)
    dmargin = np.full(shape, np.nan)
    sufficient = np.zeros(shape, dtype=bool)
    total = stable.size
    for k, (iy, ix) in enumerate(np.ndindex(shape)):
        point = config.replace({x.path: float(x.values[ix]), y.path: float(y.values[iy])})
        rep = analyze(point)
        report = rep.to_dict()
        stable[iy, ix] = bool(report["internally_stable"])
        hinf = [np.inf if e["norm"] is None else e["norm"] for e in report.get("hinf", [])]
        r = max(len(hinf), 1)
        if stable[iy, ix] and hinf:
            margin[iy, ix] = 1.0 / r - max(hinf)
        elif stable[iy, ix] and not paper:
            ratios = [v.spacing_ratio.norm for v in rep.vehicles if v.spacing_ratio is not None]
            margin[iy, ix] = 1.0 - max(ratios, default=1.0)
        dm = report.get("delay_margin")
        dmargin[iy, ix] = np.inf if dm is None else float(dm)
        sufficient[iy, ix] = bool(report["sufficient_conditions_hold"])
        if progress is not None:
            progress(k + 1, total)
    return {
        "internally_stable": stable,
        "string_margin": margin,
        "delay_margin": dmargin,
        "sufficient": sufficient,
    }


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
    every_vehicle: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> StabilityMap:
    """The exact stability map of ``config`` over ``x`` × ``y``.

    By default the closed form is evaluated for the platoon's design ``r`` (the vehicles with
    ``r_i = r``, as in the paper's analysis); ``every_vehicle`` includes the first followers,
    which listen to ``r_i = i < r`` predecessors and need a larger headway.
    """
    require_linearization(config)
    if x.path == y.path:
        raise ConfigError(f"--y: must differ from --x, both are {x.path!r}")
    if np.any(x.values <= 0) and x.symbol in ("kp", "tau"):
        raise ConfigError(f"--x: {x.path} must be > 0 on the whole axis")
    if np.any(y.values <= 0) and y.symbol in ("kp", "tau"):
        raise ConfigError(f"--y: {y.path} must be > 0 on the whole axis")
    for axis, opt in ((x, "--x"), (y, "--y")):
        if np.any(axis.values < 0):
            raise ConfigError(f"{opt}: {axis.path} must be >= 0 on the whole axis")
    if homogeneous_mpf(config):
        xx, yy = np.meshgrid(x.values, y.values)
        out = _closed_form(config, {x.symbol: xx, y.symbol: yy}, every_vehicle)
        method = "closed-form"
        covered = _r_values(config, every_vehicle)
    else:
        covered = _r_values(config, every_vehicle=True)
        out = _general(config, x, y, progress)
        method = "interconnection"
    criterion = "paper" if paper_law(config) else "error"
    return StabilityMap(
        x=x, y=y, method=method, r=covered, config=config, criterion=criterion, **out
    )
