"""Per-link channel parameters from ``[comms]`` and its ``links[]`` overrides.

Every directed link ``sender -> receiver`` of the topology is one channel. Its parameters
are packed in a float64 row (columns :data:`COLUMNS`) so that the compiled engine can read
them for many runs at once. A link is in one of two modes:

continuous (no beacon ``rate`` and no ``jitter``)
    at every step the receiver gets the sender's state delayed by exactly Δ, interpolated
    from the stored history with the exact lag solution (Δ need not be a multiple of dt),
    so the time domain matches the analysis with ``e^{-jωΔ}``; a loss drops that step's
    sample and the receiver keeps the previous one.
beacon (a ``rate`` or a ``jitter``)
    the sender samples its state (p, v, a, u) at the beacon rate (every step with jitter
    only); each packet carries a sequence number and its send time and arrives at
    ``send + Δ + jitter`` (the total delay kept >= 0). Packets may overtake each other;
    the receiver keeps the newest by sequence number and drops older ones arriving late.
    In-flight packets per link are bounded (:func:`flight_capacity`, from the delay and a
    high quantile of the jitter); a packet that would overflow it is dropped.

Losses are drawn per packet and link (continuous links: one packet per step) from the
run's seeded counter-based generator. What the receiver holds is used as is
(``stale = "hold"``) or extrapolated over its age ``t - t_sent`` with its acceleration
(``stale = "predict"``: ``p + v age + a age^2 / 2``, ``v + a age``); on a continuous link
the age includes Δ, so predict also compensates the delay. At t = 0 every receiver holds
its neighbours' initial state, sent at t = 0. A follower whose data from any neighbour is
older than ``comms.timeout`` (by the age above) runs the fallback controller on its own
sensors until fresh data arrives.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.config import CommsSection, GilbertElliott, LinkSection
from platoonlab.config.comms import Jitter

FloatArray = npt.NDArray[np.float64]

COLUMNS = (
    "delay",  # Δ [s]
    "beacon",  # 1: beacon mode, 0: continuous
    "period",  # beacon period [s] (dt when only jitter is set)
    "jitter_kind",  # 0 none, 1 uniform, 2 normal, 3 exponential
    "jitter",  # max, std or mean of the jitter [s]
    "loss_model",  # 0 Bernoulli, 1 Gilbert-Elliott
    "loss",  # Bernoulli loss probability
    "p_gb",  # Gilbert-Elliott good -> bad per packet
    "p_bg",  # Gilbert-Elliott bad -> good per packet
    "loss_good",  # loss probability in the good state
    "loss_bad",  # loss probability in the bad state
)
COL = {name: k for k, name in enumerate(COLUMNS)}

JITTER_KINDS = {"uniform": (1, "max"), "normal": (2, "std"), "exponential": (3, "mean")}
"""Registry of jitter distributions: name -> (code in the engine, parameter field)."""

# Jitter quantile (in units of its parameter) that sizes the in-flight packet buffer.
_JITTER_SPAN = {0: 0.0, 1: 1.0, 2: 6.0, 3: 10.0}


@dataclass(frozen=True)
class LinkParams:
    """The effective channel of one link: ``[comms]`` with its ``[[comms.links]]``
    override merged field by field (the one merge; the simulator's rows and the runtime's
    network emulation both start from it). Units: s, Hz, probabilities per packet."""

    delay: float
    jitter: Jitter | None
    rate: float | None
    loss: float
    loss_model: str
    gilbert_elliott: GilbertElliott | None

    @classmethod
    def of(cls, comms: CommsSection, link: LinkSection | None) -> LinkParams:
        """``comms`` where ``link`` (an override, or ``None``) leaves a field unset."""

        def pick(name: str) -> Any:
            value = getattr(link, name) if link is not None else None
            return getattr(comms, name) if value is None else value

        return cls(**{f.name: pick(f.name) for f in fields(cls)})

    @classmethod
    def between(cls, comms: CommsSection, sender: int, receiver: int) -> LinkParams:
        """The effective channel of the link ``sender -> receiver``."""
        link = next(
            (ln for ln in comms.links if (ln.sender, ln.receiver) == (sender, receiver)), None
        )
        return cls.of(comms, link)


def link_row(comms: CommsSection, link: LinkSection | None, dt: float) -> FloatArray:
    """The parameter row of one link (``link`` overrides ``comms`` where set)."""
    lp = LinkParams.of(comms, link)
    row = np.zeros(len(COLUMNS))
    row[COL["delay"]] = float(lp.delay)
    if lp.jitter is not None:
        code, field = JITTER_KINDS[lp.jitter.dist]
        row[COL["jitter_kind"]] = code
        row[COL["jitter"]] = float(getattr(lp.jitter, field))
    if lp.rate is not None or lp.jitter is not None:
        row[COL["beacon"]] = 1.0
        row[COL["period"]] = 1.0 / lp.rate if lp.rate is not None else dt
    row[COL["loss"]] = float(lp.loss)
    if lp.loss_model == "gilbert-elliott":
        ge = lp.gilbert_elliott
        assert ge is not None  # the config requires it with this model
        row[COL["loss_model"]] = 1.0
        row[COL["p_gb"]] = ge.p_gb
        row[COL["p_bg"]] = ge.p_bg
        row[COL["loss_good"]] = ge.loss_good
        row[COL["loss_bad"]] = ge.loss_bad
    return row


def link_table(comms: CommsSection, links: Sequence[tuple[int, int]], dt: float) -> FloatArray:
    """Rows of :func:`link_row` for the directed ``links`` ``(sender, receiver)``."""
    overrides = {(ln.sender, ln.receiver): ln for ln in comms.links}
    return np.array([link_row(comms, overrides.get(lk), dt) for lk in links]).reshape(
        len(links), len(COLUMNS)
    )


def flight_capacity(rows: FloatArray) -> int:
    """Packets a link must hold in flight so that none is dropped for lack of room."""
    if rows.size == 0:
        return 1
    beacon = rows[:, COL["beacon"]] > 0
    if not beacon.any():
        return 1
    r = rows[beacon]
    span = (
        r[:, COL["delay"]]
        + np.array([_JITTER_SPAN[int(k)] for k in r[:, COL["jitter_kind"]]]) * r[:, COL["jitter"]]
    )
    return int(min(4096, max(4, np.max(np.ceil(span / r[:, COL["period"]])) + 4)))
