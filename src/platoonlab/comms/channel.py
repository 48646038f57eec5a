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

Losses are drawn per packet and link (continuous links: one packet per step) by the link's
registered loss model, jitter by its registered distribution (:mod:`platoonlab.comms.models`),
from the run's seeded counter-based generator. What the receiver holds is used as is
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

from platoonlab.comms import models
from platoonlab.comms.rng import run_seed
from platoonlab.config import CommsSection, LinkSection, LossParams
from platoonlab.config.comms import Jitter

FloatArray = npt.NDArray[np.float64]

COLUMNS = (
    "delay",  # Δ [s]
    "beacon",  # 1: beacon mode, 0: continuous
    "period",  # beacon period [s] (dt when only jitter is set)
    "jitter_kind",  # 0 none, else 1 + the distribution's index (models.JITTER_MODELS)
    *(f"jitter{m}" for m in range(models.JITTER_WIDTH)),  # its parameter vector
    "loss_model",  # the model's index in models.LOSS_MODELS (0: Bernoulli)
    *(f"loss{m}" for m in range(models.LOSS_WIDTH)),  # its parameter vector
)
COL = {name: k for k, name in enumerate(COLUMNS)}
COL["loss"] = COL["loss0"]  # Bernoulli's p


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
    gilbert_elliott: LossParams | None
    loss_params: LossParams | None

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

    def row(self, dt: float) -> FloatArray:
        """The parameter row of the link (columns :data:`COLUMNS`)."""
        row = np.zeros(len(COLUMNS))
        row[COL["delay"]] = float(self.delay)
        if self.jitter is not None:
            jm = models.jitter(self.jitter.dist)
            row[COL["jitter_kind"]] = jm.code
            par = jm.pack(self.jitter)
            row[COL["jitter0"] : COL["jitter0"] + len(par)] = par
        if self.rate is not None or self.jitter is not None:
            row[COL["beacon"]] = 1.0
            row[COL["period"]] = 1.0 / self.rate if self.rate is not None else dt
        lm = models.loss(self.loss_model)
        row[COL["loss_model"]] = lm.code
        par = lm.pack(self)
        row[COL["loss0"] : COL["loss0"] + len(par)] = par
        return row


def link_row(comms: CommsSection, link: LinkSection | None, dt: float) -> FloatArray:
    """The parameter row of one link (``link`` overrides ``comms`` where set)."""
    return LinkParams.of(comms, link).row(dt)


def link_table(comms: CommsSection, links: Sequence[tuple[int, int]], dt: float) -> FloatArray:
    """Rows of :func:`link_row` for the directed ``links`` ``(sender, receiver)``."""
    overrides = {(ln.sender, ln.receiver): ln for ln in comms.links}
    return np.array([link_row(comms, overrides.get(lk), dt) for lk in links]).reshape(
        len(links), len(COLUMNS)
    )


def jitter_span(row: FloatArray) -> float:
    """A high quantile of the extra delay of the link of ``row`` [s] (0 without jitter)."""
    kind = int(row[COL["jitter_kind"]])
    if kind == 0:
        return 0.0
    jm = list(models.JITTER_MODELS.values())[kind - 1]
    j0 = COL["jitter0"]
    return float(jm.span(tuple(row[j0 : j0 + models.JITTER_WIDTH])))


def flight_capacity(rows: FloatArray) -> int:
    """Packets a link must hold in flight so that none is dropped for lack of room."""
    if rows.size == 0:
        return 1
    beacon = rows[:, COL["beacon"]] > 0
    if not beacon.any():
        return 1
    r = rows[beacon]
    span = r[:, COL["delay"]] + np.array([jitter_span(row) for row in r])
    return int(min(4096, max(4, np.max(np.ceil(span / r[:, COL["period"]])) + 4)))


class LinkChannel:
    """The channel models of one link for a caller outside the compiled engines (the
    runtime's network emulation): the same registered draws on the same row, seed, link
    index and packet counter, so packet ``n`` of a link is lost (and delayed) exactly as
    packet ``n`` of the same link in a simulation of the same config."""

    def __init__(self, params: LinkParams, seed: int, link: int, dt: float = 0.01) -> None:
        self.params = params
        self.row = params.row(dt)
        self.seed = run_seed(seed)
        self.link = link
        self.state = np.zeros(models.LOSS_STATE)
        self._loss = models.loss(params.loss_model).draw
        l0 = COL["loss0"]
        self._loss_par = self.row[l0 : l0 + models.LOSS_WIDTH].copy()
        kind = int(self.row[COL["jitter_kind"]])
        self._jitter = list(models.JITTER_MODELS.values())[kind - 1].draw if kind else None
        j0 = COL["jitter0"]
        self._jitter_par = self.row[j0 : j0 + models.JITTER_WIDTH].copy()

    def lost(self, counter: int, distance: float) -> bool:
        """Is packet ``counter`` lost, sent over ``distance`` [m]? Moves the link's state."""
        return bool(self._loss(self._loss_par, self.state, self.seed, self.link, counter, distance))

    def delay(self, counter: int) -> float:
        """The total delay of packet ``counter`` [s]: Δ plus its jitter, kept >= 0."""
        extra = 0.0
        if self._jitter is not None:
            extra = float(self._jitter(self._jitter_par, self.seed, self.link, counter))
        return max(0.0, float(self.params.delay) + extra)
