"""The fake's onboard state estimator (a small stand-in for the firmware's Kalman filter).

``onboard`` holds the estimator, ``output`` its output record, ``attitude`` the quaternion
arithmetic and the boot gyro calibration, ``axis_filter`` the per-axis position/velocity
Kalman filter.
"""

from groundstation.sim.estimator.onboard import OnboardEstimator
from groundstation.sim.estimator.output import EstimatorOutput

__all__ = ["EstimatorOutput", "OnboardEstimator"]
