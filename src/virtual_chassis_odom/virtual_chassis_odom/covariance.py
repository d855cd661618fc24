"""Covariances reported with the odometry: a simple drift model stated in the README.

The motion model has no noise model of its own; its errors grow with the motion. Following
the paper's held-out errors (Tables 3 and 4: distance errors of 5 to 18 %, heading errors of
10 to 20 degrees on metre-scale translations, 34 to 70 % on turn-in-place), the standard
deviation of x and y is ``sigma_translation_per_m`` times the distance travelled, and that
of yaw is ``sigma_yaw_per_m`` times the distance plus ``sigma_yaw_per_rad`` times the angle
turned (both accumulated along the path). z, roll and pitch are not estimated (variance
1e6). Twist covariances use the same factors on the step's speeds.

While joints are held (a servo not answering, :mod:`virtual_chassis_odom.joint_input`) the
model sees part of the shape frozen and can miss motion at up to the robot's speed: the
standard deviations then grow by ``sigma_degraded_m_per_s`` (x, y) and
``sigma_degraded_rad_per_s`` (yaw) times the time spent degraded since the last reset, and
the twist's by those rates themselves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CovarianceModel"]

_UNOBSERVED = 1e6
_TEMPLATE = np.zeros(36)
_TEMPLATE[[14, 21, 28]] = _UNOBSERVED


@dataclass(frozen=True)
class CovarianceModel:
    """Drift factors: std per metre travelled (x, y, yaw) and per radian turned (yaw)."""

    sigma_translation_per_m: float = 0.10
    sigma_yaw_per_m: float = 0.35
    sigma_yaw_per_rad: float = 0.7
    sigma_degraded_m_per_s: float = 0.1
    sigma_degraded_rad_per_s: float = 0.2

    def pose(self, distance_m: float, turned_rad: float, degraded_s: float = 0.0) -> np.ndarray:
        """Row-major 6x6 pose covariance (x, y, z, roll, pitch, yaw), shape (36,).

        ``degraded_s``: time spent with held joints since the last reset (s).
        """
        sxy = self.sigma_translation_per_m * distance_m + self.sigma_degraded_m_per_s * degraded_s
        syaw = (
            self.sigma_yaw_per_m * distance_m
            + self.sigma_yaw_per_rad * abs(turned_rad)
            + self.sigma_degraded_rad_per_s * degraded_s
        )
        return self._diag(sxy, syaw, floor=1e-9)

    def twist(self, speed_m_s: float, yaw_rate_rad_s: float, degraded: bool = False) -> np.ndarray:
        """Row-major 6x6 twist covariance (vx, vy, vz, wx, wy, wz), shape (36,).

        ``degraded``: the step used held joints.
        """
        sv = self.sigma_translation_per_m * abs(speed_m_s)
        sw = self.sigma_yaw_per_m * abs(speed_m_s) + self.sigma_yaw_per_rad * abs(yaw_rate_rad_s)
        if degraded:
            sv += self.sigma_degraded_m_per_s
            sw += self.sigma_degraded_rad_per_s
        return self._diag(sv, sw, floor=1e-9)

    @staticmethod
    def _diag(s_xy: float, s_yaw: float, floor: float) -> np.ndarray:
        cov = _TEMPLATE.copy()  # diagonal entries 0, 7, 14, 21, 28, 35 of the row-major 6x6
        cov[0] = cov[7] = max(s_xy**2, floor)
        cov[35] = max(s_yaw**2, floor)
        return cov
