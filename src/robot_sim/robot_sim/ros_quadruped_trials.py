"""The experimenter over DDS for the quadruped: one gait from rest, recorded to a bag.

The quadruped's stack has no odometry; otherwise it is the snake's routine
(:class:`robot_sim.ros_trials.TrialRunner`): stop the planner, give it the gait at phase 0
(it then holds the gait's first shape and the driver brings the servos there), put the
robot back at the start in that shape (the twin's reset), record, start the planner, stop
it after the wanted number of cycles, record the robot at rest, close the bag. The gait's
start and stop come from the planner's own stamps (see :mod:`robot_sim.ros_trials`), hence
the cycles it really ran.
"""

from __future__ import annotations

from pathlib import Path

from robot_sim.ros_trials import RecordedGait, TrialRunner

__all__ = ["QuadrupedTrialRunner", "quadruped_topics"]


def quadruped_topics(body: str = "quadruped") -> dict[str, str]:
    """What a quadruped trial's bag holds: joint states, the mocap pose, the trajectories."""
    return {
        "/joint_states": "sensor_msgs/msg/JointState",
        f"/mocap/{body}/pose": "geometry_msgs/msg/PoseStamped",
        "/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    }


class QuadrupedTrialRunner(TrialRunner):
    """:class:`TrialRunner` without odometry, recording the planner's trajectories too."""

    def __init__(
        self, joint_names, body: str = "quadruped", domain_id: int | None = None, twin=None
    ):
        """``twin``: the lockstep twin, as for :class:`TrialRunner`."""
        super().__init__(
            joint_names,
            odometry=None,
            topics=quadruped_topics(body),
            domain_id=domain_id,
            twin=twin,
        )

    def run_gait(
        self,
        twin,
        gait: str,
        q0,
        bag: Path,
        run_s: float,
        settle_s: float = 0.8,
        rest_s: float = 0.3,
        after_s: float = 0.6,
    ) -> RecordedGait:
        """Run ``gait`` from rest at phase 0 for ``run_s`` seconds and record it to ``bag``.

        ``twin``: a :class:`~robot_sim.twin_process.TwinProcess` (or anything with
        ``reset(q, x, y, yaw)``); ``q0``: the gait's shape at phase 0 (the planner's hold).
        """
        self.trigger("stop")
        self.set_planner(gait=gait, direction=1, phase=0.0)
        self.spin_for(settle_s)  # the driver brings the servos to the gait's first shape
        twin.reset(q0, 0.0, 0.0, 0.0)  # the experimenter puts the robot back at the start
        self.spin_for(0.3)
        return self.record_gait(bag, run_s, lead_s=rest_s, after_s=after_s)
