"""Identify the real platoon from a recording: lags tau, V2V delay and loss, sensor noise.

``tau``
    Output-error least squares on the exact discretisation of eq. ``vehicel_model``
    (``tau a' + a = u``, zero-order hold, :func:`platoonlab.model.lag.zoh_coefficients`):
    the recorded command drives the model and ``tau`` with the initial state is fitted so
    that the modelled speed matches the measured one. Fitting the output (not the
    equation error ``a[k+1] - e a[k]``) keeps sensor noise out of the regressors, so the
    estimate is not biased towards 0. A speed set-point command (``cmd_vel``) drives the
    first-order lag ``tau v' + v = v_cmd`` instead (its derivative is the same model).
    The standard error comes from the Jacobian, inflated for the residuals' lag-1
    autocorrelation (effective sample size ``n (1 - rho) / (1 + rho)``).
``links``
    delay = received - sent on one clock; loss from the sequence numbers (missing numbers
    between the first and the last received, duplicates ignored), robust to reordering.
``noise``
    the standard deviation of each raw sensor series about a smooth signal: the deviation
    of every sample from the straight line through its neighbours, normalised by its own
    variance factor ``1 + w^2 + (1 - w)^2``; its std over the samples within
    ``OUTLIER`` robust deviations (1.4826 MAD) of the median, so that steps and glitches
    do not count and white noise is estimated with full efficiency.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

from platoonlab.errors import InputError
from platoonlab.experiment.align import Aligned, ClockOffsets
from platoonlab.experiment.tracks import CommandKind, FloatArray, LinkTrack, Recording, Series
from platoonlab.model.lag import zoh_coefficients

TAU_BOUNDS = (1e-3, 100.0)
"""Range of lags the fit searches [s]."""

OUTLIER = 4.0
"""Deviations beyond this many robust standard deviations are not noise (noise_std)."""


@dataclass(frozen=True)
class TauEstimate:
    """A vehicle's identified lag ``tau`` [s], its standard error [s] and the fit's residual."""

    vehicle: int
    tau: float
    stderr: float
    rmse: float  # speed residual [m/s]
    samples: int
    excited: bool  # did the command vary enough to tell tau (False: not identifiable)

    def to_dict(self) -> dict[str, object]:
        return {
            "vehicle": self.vehicle,
            "tau": self.tau,
            "stderr": self.stderr,
            "rmse_speed": self.rmse,
            "samples": self.samples,
            "excited": self.excited,
        }


def _simulate(
    tau: float, v0: float, a0: float, u: FloatArray, dt: float, kind: CommandKind
) -> FloatArray:
    """The speed [m/s] of the lag driven by ``u`` (held over each ``dt`` [s])."""
    c = zoh_coefficients(np.array([tau]), dt)
    e = float(c.a_a[0])
    k = np.arange(u.size)
    if kind == "speed":
        # tau v' + v = c  =>  v[k+1] = e v[k] + (1 - e) c[k]
        forced = lfilter([0.0, 1.0 - e], [1.0, -e], u)
        out: FloatArray = forced + v0 * e**k
        return out
    a = lfilter([0.0, 1.0 - e], [1.0, -e], u) + a0 * e**k
    dv = float(c.v_a[0]) * a + float(c.v_u[0]) * u
    v: FloatArray = v0 + np.concatenate(([0.0], np.cumsum(dv[:-1])))
    return v


def _segment(u: FloatArray, v: FloatArray) -> slice:
    """The longest stretch where both command and speed are present."""
    ok = np.isfinite(u) & np.isfinite(v)
    if not ok.any():
        return slice(0, 0)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], ok.astype(np.int8), [0]))))
    starts, ends = edges[::2], edges[1::2]
    m = int(np.argmax(ends - starts))
    return slice(int(starts[m]), int(ends[m]))


def fit_tau(
    u: FloatArray, v: FloatArray, dt: float, kind: CommandKind = "acceleration", vehicle: int = 0
) -> TauEstimate:
    """Fit ``tau`` [s] from command ``u`` and measured speed ``v`` on a grid of step ``dt``."""
    seg = _segment(u, v)
    uu, vv = u[seg], v[seg]
    if uu.size < 20:
        raise InputError(f"vehicle {vehicle}: too few samples with command and speed to fit tau")
    spread = float(np.ptp(uu))
    excited = spread > 1e-9
    if not excited:
        return TauEstimate(vehicle, float("nan"), float("inf"), float("nan"), uu.size, False)

    def residual(theta: FloatArray) -> FloatArray:
        tau = float(np.exp(theta[0]))
        return _simulate(tau, theta[1], theta[2], uu, dt, kind) - vv

    a0 = 0.0 if kind == "speed" else float(uu[0])
    bounds = ([np.log(TAU_BOUNDS[0]), -np.inf, -np.inf], [np.log(TAU_BOUNDS[1]), np.inf, np.inf])
    # A few starts: the cost is not convex in tau.
    fits = [
        least_squares(residual, np.array([np.log(g), float(vv[0]), a0]), bounds=bounds)
        for g in (0.1, 0.5, 2.0)
    ]
    best = min(fits, key=lambda sol: float(sol.cost))
    r = best.fun
    tau = float(np.exp(best.x[0]))
    n = r.size
    dof = max(n - 3, 1)
    s2 = float(r @ r) / dof
    jac = best.jac if kind == "acceleration" else best.jac[:, :2]
    try:
        cov = np.linalg.inv(jac.T @ jac) * s2
        se_log = float(np.sqrt(max(cov[0, 0], 0.0)))
    except np.linalg.LinAlgError:
        se_log = float("inf")
    rho = float(np.corrcoef(r[:-1], r[1:])[0, 1]) if n > 3 and np.std(r) > 0 else 0.0
    rho = min(max(rho, 0.0), 0.999)
    inflate = np.sqrt((1 + rho) / (1 - rho))
    return TauEstimate(
        vehicle, tau, tau * se_log * float(inflate), float(np.sqrt(np.mean(r * r))), n, True
    )


# --------------------------------------------------------------------------- links
@dataclass(frozen=True)
class LinkEstimate:
    """Realised delay distribution [s] and loss of one V2V link ``sender -> receiver``."""

    sender: int
    receiver: int
    received: int  # distinct sequence numbers received
    expected: int  # last - first + 1
    duplicates: int
    reordered: int  # arrivals older than one already received
    delay_mean: float
    delay_std: float
    delay_min: float
    delay_median: float
    delay_p95: float
    delay_max: float

    @property
    def lost(self) -> int:
        return self.expected - self.received

    @property
    def loss(self) -> float:
        return self.lost / self.expected if self.expected else 0.0

    def to_dict(self) -> dict[str, object]:
        out: dict[str, object] = {k: getattr(self, k) for k in self.__dataclass_fields__}
        out["lost"] = self.lost
        out["loss"] = self.loss
        return out


def link_stats(link: LinkTrack) -> LinkEstimate:
    """Delay and loss of ``link`` (its stamps already on one clock)."""
    if len(link) == 0:
        raise InputError(f"link {link.sender}->{link.receiver}: no messages")
    seq = link.seq
    distinct, first = np.unique(seq, return_index=True)
    running_max = np.maximum.accumulate(seq)
    reordered = int(np.sum(seq[1:] < running_max[:-1]))
    keep = np.sort(first)  # the first arrival of every sequence number
    delay = link.received[keep] - link.sent[keep]
    return LinkEstimate(
        sender=link.sender,
        receiver=link.receiver,
        received=int(distinct.size),
        expected=int(distinct[-1] - distinct[0] + 1),
        duplicates=int(seq.size - distinct.size),
        reordered=reordered,
        delay_mean=float(np.mean(delay)),
        delay_std=float(np.std(delay, ddof=1)) if delay.size > 1 else 0.0,
        delay_min=float(np.min(delay)),
        delay_median=float(np.median(delay)),
        delay_p95=float(np.percentile(delay, 95)),
        delay_max=float(np.max(delay)),
    )


# --------------------------------------------------------------------------- noise
def noise_std(series: Series) -> float:
    """Standard deviation of the white noise on a smooth ``series`` (module docstring)."""
    t, y = series.t, series.y
    if t.size < 5:
        return float("nan")
    h0, h1 = t[1:-1] - t[:-2], t[2:] - t[1:-1]
    w = h1 / (h0 + h1)  # weight of the left neighbour in the line at the middle sample
    dev = y[1:-1] - (w * y[:-2] + (1 - w) * y[2:])
    z = dev / np.sqrt(1 + w * w + (1 - w) ** 2)
    centre = float(np.median(z))
    robust = 1.4826 * float(np.median(np.abs(z - centre)))
    if robust == 0.0:
        return 0.0
    inliers = z[np.abs(z - centre) <= OUTLIER * robust]  # steps, glitches out
    return float(np.std(inliers, ddof=1)) if inliers.size > 1 else robust


@dataclass(frozen=True)
class NoiseEstimate:
    """Per vehicle sensor noise std: range [m], speed [m/s], acceleration [m/s^2] (NaN: none)."""

    vehicle: int
    gap: float
    speed: float
    accel: float

    def to_dict(self) -> dict[str, object]:
        return {"vehicle": self.vehicle, "gap": self.gap, "speed": self.speed, "accel": self.accel}


# --------------------------------------------------------------------------- all of it
@dataclass(frozen=True)
class Identification:
    """Everything :func:`identify` found in one recording."""

    taus: tuple[TauEstimate, ...]
    links: tuple[LinkEstimate, ...]
    noise: tuple[NoiseEstimate, ...]
    offsets: ClockOffsets
    command_kind: CommandKind
    source: str = ""
    notes: tuple[str, ...] = field(default=())

    @property
    def n(self) -> int:
        return len(self.noise)

    def tau(self) -> float:
        """The inverse-variance weighted mean lag over the vehicles that could be fitted [s]."""
        good = [e for e in self.taus if e.excited and np.isfinite(e.stderr) and e.stderr > 0]
        if not good:
            fitted = [e.tau for e in self.taus if e.excited]
            if not fitted:
                raise InputError(f"{self.source}: no vehicle's command varied; tau unknown")
            return float(np.median(fitted))
        w = np.array([1 / e.stderr**2 for e in good])
        return float(np.sum(w * [e.tau for e in good]) / np.sum(w))

    def pooled_delay(self) -> tuple[float, float]:
        """Mean and std of the delay over every received message of every link [s]."""
        if not self.links:
            return float("nan"), float("nan")
        count = np.array([ln.received for ln in self.links], dtype=np.float64)
        mean = np.array([ln.delay_mean for ln in self.links])
        std = np.array([ln.delay_std for ln in self.links])
        m = float(np.sum(count * mean) / np.sum(count))
        var = float(np.sum(count * (std**2 + (mean - m) ** 2)) / np.sum(count))
        return m, float(np.sqrt(var))

    def pooled_loss(self) -> float:
        exp = sum(ln.expected for ln in self.links)
        return sum(ln.lost for ln in self.links) / exp if exp else 0.0

    def to_dict(self) -> dict[str, object]:
        mean, std = self.pooled_delay()
        return {
            "source": self.source,
            "command_kind": self.command_kind,
            "tau": [e.to_dict() for e in self.taus],
            "links": [ln.to_dict() for ln in self.links],
            "noise": [e.to_dict() for e in self.noise],
            "clock_offsets": self.offsets.to_dict(),
            "delay_mean": mean,
            "delay_std": std,
            "loss": self.pooled_loss(),
            "notes": list(self.notes),
        }

    def __str__(self) -> str:
        lines = [f"identified from {self.source}" if self.source else "identified"]
        lines.append("vehicle  tau [s]          speed rmse   noise: range  speed    accel")
        for e, nz in zip(self.taus, self.noise, strict=True):
            tau = f"{e.tau:6.3f} ± {e.stderr:5.3f}" if e.excited else "   (no excitation)"
            lines.append(
                f"{e.vehicle:7d}  {tau:15s}  {e.rmse:9.4f}    {_f(nz.gap)}  {_f(nz.speed)}"
                f"  {_f(nz.accel)}"
            )
        if self.links:
            lines.append("link   received  lost   loss    delay mean  std     p95 [s]")
            for ln in self.links:
                lines.append(
                    f"{ln.sender}->{ln.receiver}   {ln.received:8d}  {ln.lost:4d}  {ln.loss:6.3f}"
                    f"  {ln.delay_mean:8.4f}  {ln.delay_std:7.4f}  {ln.delay_p95:7.4f}"
                )
        off = ", ".join(
            f"{x:+.3f} ({m})"
            for x, m in zip(self.offsets.offsets, self.offsets.methods, strict=True)
        )
        lines.append(f"clock offsets [s]: {off}")
        lines.extend(f"note: {x}" for x in self.notes)
        return "\n".join(lines)


def _f(x: float) -> str:
    return "   –   " if not np.isfinite(x) else f"{x:7.4f}"


def identify(rec: Recording, aligned: Aligned) -> Identification:
    """Identify ``rec`` (its signals on ``aligned``'s grid, clocks per ``aligned.offsets``)."""
    shifted = rec.shifted(aligned.offsets.offsets)
    taus = []
    notes = list(rec.notes)
    for i in range(rec.n):
        u = aligned.u[:, i]
        if not np.isfinite(u).any():
            taus.append(TauEstimate(i, float("nan"), float("inf"), float("nan"), 0, False))
            notes.append(f"vehicle {i}: no command recorded, tau not identified")
            continue
        est = fit_tau(u, aligned.v[:, i], aligned.dt, aligned.command_kind, vehicle=i)
        if not est.excited:
            notes.append(f"vehicle {i}: constant command, tau not identifiable")
        taus.append(est)
    links = tuple(link_stats(ln) for _, ln in sorted(shifted.links.items()) if len(ln))
    noise = tuple(
        NoiseEstimate(
            i,
            *(
                noise_std(s) if (s := rec.signal(i, name)) is not None else float("nan")
                for name in ("gap", "v", "a")
            ),
        )
        for i in range(rec.n)
    )
    return Identification(
        tuple(taus), links, noise, aligned.offsets, rec.command_kind, rec.source, tuple(notes)
    )
