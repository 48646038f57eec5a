"""Channel models: delay, jitter, loss models, beacon rate, staleness.

:mod:`~platoonlab.comms.models` holds the registries of loss models and jitter
distributions, one module each registers the built-ins (:mod:`~.bernoulli`,
:mod:`~.gilbert_elliott`, :mod:`~.distance`, :mod:`~.jitter`),
:mod:`~platoonlab.comms.channel` packs ``[comms]`` into per-link rows,
:mod:`~platoonlab.comms.kernel` holds the compiled channel steps the engine calls and
:mod:`~platoonlab.comms.rng` the counter-based random numbers behind every draw.
"""

# The built-in models, registered in this order (their codes in a link's row).
from platoonlab.comms import bernoulli, gilbert_elliott, distance, jitter  # noqa: F401  # isort: skip
from platoonlab.comms.channel import COLUMNS, flight_capacity, link_row, link_table
from platoonlab.comms.models import JITTER_MODELS, LOSS_MODELS, jitter_model, loss_model

__all__ = [
    "COLUMNS",
    "JITTER_MODELS",
    "LOSS_MODELS",
    "flight_capacity",
    "jitter_model",
    "link_row",
    "link_table",
    "loss_model",
]
