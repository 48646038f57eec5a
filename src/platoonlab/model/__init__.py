"""Vehicle dynamics: the third-order powertrain-lag model and its exact discretisation."""

from platoonlab.model.lag import LagCoefficients, lag_step, zoh_coefficients

__all__ = ["LagCoefficients", "lag_step", "zoh_coefficients"]
