"""Channel models: delay, jitter, Bernoulli and Gilbert–Elliott loss, beacon rate, staleness.

:mod:`~platoonlab.comms.channel` packs ``[comms]`` into per-link rows,
:mod:`~platoonlab.comms.kernel` holds the compiled channel steps the engine calls and
:mod:`~platoonlab.comms.rng` the counter-based random numbers behind every draw.
"""

from platoonlab.comms.channel import COLUMNS, JITTER_KINDS, flight_capacity, link_row, link_table

__all__ = ["COLUMNS", "JITTER_KINDS", "flight_capacity", "link_row", "link_table"]
