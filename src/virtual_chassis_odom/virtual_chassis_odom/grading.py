"""Live self-grading of the odometry against a ground-truth pose (no rclpy).

The node (``truth_topic``) hands every odometry pose it publishes and every ground-truth pose
(``geometry_msgs/PoseStamped``, e.g. from motion capture) to a :class:`DriftGrader`. Each
odometry pose is compared with the truth at its stamp (linear interpolation between the two
truth samples around it, or the nearest one, each at most ``max_age_s`` away; none: that
pose is not graded). Both are taken in their own frame at the first graded pose since the
last reset (as the paper's section 4.1 takes a trial's start frame), so the odometry's and
the motion-capture body's frames need not agree:

- position error ``e = ||p_est - p_true||`` of the relative positions, m;
- distance travelled ``s``: the path length of the matched truth positions since the reset;
- **drift per metre** ``e / s`` (``nan`` below ``min_distance_m``: a few mm of travel say
  nothing), the quantity the covariance model's ``sigma_translation_per_m`` claims;
- **heading error** ``wrap(θ_est - θ_true)`` of the relative headings, rad.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from virtual_chassis_odom.errors import OdometryError
from virtual_chassis_odom.metrics import relative_pose

__all__ = ["DriftGrader", "Grade"]


@dataclass(frozen=True)
class Grade:
    """The running grade since the last reset.

    Attributes
    ----------
    stamp_ns : int
        Stamp of the last graded odometry pose.
    graded : int
        Odometry poses graded since the reset.
    distance_m : float
        Path length of the ground truth since the reset, m.
    position_error_m : float
        Distance between the odometry's and the truth's relative positions, m.
    drift_per_m : float
        ``position_error_m / distance_m`` (nan below the minimum distance).
    heading_error_rad : float
        Odometry's minus truth's heading change since the reset, wrapped to [-pi, pi).
    """

    stamp_ns: int
    graded: int
    distance_m: float
    position_error_m: float
    drift_per_m: float
    heading_error_rad: float

    def as_pairs(self) -> list[tuple[str, str]]:
        """Key-value strings, for ``diagnostic_msgs/KeyValue``."""
        return [
            ("drift_per_m", f"{self.drift_per_m:.6g}"),
            ("heading_error_rad", f"{self.heading_error_rad:.6g}"),
            ("heading_error_deg", f"{math.degrees(self.heading_error_rad):.4g}"),
            ("position_error_m", f"{self.position_error_m:.6g}"),
            ("distance_m", f"{self.distance_m:.6g}"),
            ("graded", str(self.graded)),
        ]


class DriftGrader:
    """Grades odometry poses against recent ground-truth poses.

    Parameters
    ----------
    max_age_s : float
        Largest gap between an odometry stamp and the truth samples used for it, s.
    min_distance_m : float
        Below this travelled distance the drift per metre is nan.
    history : int
        Truth samples kept (the newest).
    """

    def __init__(
        self, max_age_s: float = 0.1, min_distance_m: float = 0.01, history: int = 400
    ) -> None:
        if not (math.isfinite(max_age_s) and max_age_s > 0):
            raise OdometryError(f"the truth's max age must be > 0 s, not {max_age_s}")
        self.max_age_ns = round(max_age_s * 1e9)
        self.min_distance_m = float(min_distance_m)
        self._stamps: deque[int] = deque(maxlen=history)
        self._poses: deque[np.ndarray] = deque(maxlen=history)
        self.refused = 0  #: truth samples refused (not finite, time not advancing)
        self.ungraded = 0  #: odometry poses with no truth near their stamp
        self.reset()

    def reset(self) -> None:
        """Start again: the next graded pose is the new reference (truth history is kept)."""
        self._est0: np.ndarray | None = None
        self._true0: np.ndarray | None = None
        self._last_true: np.ndarray | None = None
        self._distance = 0.0
        self._graded = 0
        self.latest: Grade | None = None

    def add_truth(self, stamp_ns: int, x: float, y: float, yaw: float) -> None:
        """Keep a ground-truth planar pose.

        Raises
        ------
        OdometryError
            Not finite, or a stamp not newer than the newest kept (the sample is dropped).
        """
        pose = np.array([x, y, yaw], float)
        if not np.all(np.isfinite(pose)):
            self.refused += 1
            raise OdometryError(f"ground truth pose {pose.tolist()} is not finite")
        if self._stamps and stamp_ns <= self._stamps[-1]:
            self.refused += 1
            raise OdometryError(
                f"ground truth time did not advance: {stamp_ns} ns after {self._stamps[-1]} ns"
            )
        if self._poses:  # keep yaw continuous, so interpolation and relative yaw are right
            prev = self._poses[-1][2]
            pose[2] = prev + (pose[2] - prev + math.pi) % (2 * math.pi) - math.pi
        self._stamps.append(int(stamp_ns))
        self._poses.append(pose)

    def truth_at(self, stamp_ns: int) -> np.ndarray | None:
        """The truth (x, y, yaw) at ``stamp_ns`` from the samples within ``max_age_s``."""
        if not self._stamps:
            return None
        stamps = np.asarray(self._stamps)
        k = int(np.searchsorted(stamps, stamp_ns))
        if k < len(stamps) and stamps[k] == stamp_ns:
            return self._poses[k].copy()
        before = k - 1 if k > 0 and stamp_ns - stamps[k - 1] <= self.max_age_ns else None
        after = k if k < len(stamps) and stamps[k] - stamp_ns <= self.max_age_ns else None
        if before is not None and after is not None:
            f = (stamp_ns - stamps[before]) / (stamps[after] - stamps[before])
            return (1.0 - f) * self._poses[before] + f * self._poses[after]
        nearest = before if before is not None else after
        return None if nearest is None else self._poses[nearest].copy()

    def grade(self, stamp_ns: int, estimate: np.ndarray) -> Grade | None:
        """Grade one odometry pose (x, y, yaw unwrapped); None if no truth is near its stamp."""
        truth = self.truth_at(stamp_ns)
        if truth is None:
            self.ungraded += 1
            return None
        est = np.asarray(estimate, float)
        if self._est0 is None:
            self._est0, self._true0 = est.copy(), truth.copy()
        else:
            self._distance += math.hypot(*(truth[:2] - self._last_true[:2]))
        self._last_true = truth
        self._graded += 1
        rel_est = relative_pose(self._est0, est)
        rel_true = relative_pose(self._true0, truth)
        error = math.hypot(*(rel_est[:2] - rel_true[:2]))
        heading = (rel_est[2] - rel_true[2] + math.pi) % (2 * math.pi) - math.pi
        drift = error / self._distance if self._distance >= self.min_distance_m else math.nan
        self.latest = Grade(
            int(stamp_ns), self._graded, self._distance, error, drift, float(heading)
        )
        return self.latest
