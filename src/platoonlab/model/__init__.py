"""Vehicle dynamics: the third-order powertrain-lag model, its exact discretisation, limits."""

from platoonlab.model.lag import LagCoefficients, coefficient_vector, lag_step, zoh_coefficients
from platoonlab.model.limits import advance, limit_command

__all__ = [
    "LagCoefficients",
    "advance",
    "coefficient_vector",
    "lag_step",
    "limit_command",
    "zoh_coefficients",
]
