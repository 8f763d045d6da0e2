"""The fake's onboard state estimator (a small stand-in for the firmware's Kalman filter).

``onboard`` holds the estimator (its model and interface), ``output`` its output record; its
arithmetic is compiled in ``groundstation.sim.estimator_kernel``.
"""

from groundstation.sim.estimator.onboard import OnboardEstimator
from groundstation.sim.estimator.output import EstimatorOutput

__all__ = ["EstimatorOutput", "OnboardEstimator"]
