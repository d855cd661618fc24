"""Virtual-chassis odometry of articulated robots: where a snake robot went, from its joint
angles alone (Enner, Rollinson and Choset, ICRA 2012).

Core modules (no ``rclpy``): :mod:`~virtual_chassis_odom.kinematics` (forward kinematics
from the URDF), :mod:`~virtual_chassis_odom.chassis` (the virtual chassis),
:mod:`~virtual_chassis_odom.model` (equations 3 to 16, online and offline),
:mod:`~virtual_chassis_odom.metrics` (eq. 17 to 20, APE/RPE), :mod:`~virtual_chassis_odom.tuning`
(τ, δ grid search), :mod:`~virtual_chassis_odom.bags` (rosbag2 trials). The ROS 2 node is
:mod:`virtual_chassis_odom.node` (imported on its own, it needs ``rclpy``).
"""

from virtual_chassis_odom.bags import BagTrial, read_trial, write_trial_bag
from virtual_chassis_odom.chassis import (
    VirtualChassisTracker,
    planar_pose_from_frame,
    virtual_chassis_frame,
    virtual_chassis_frames,
)
from virtual_chassis_odom.config import load_config, params_from_config
from virtual_chassis_odom.covariance import CovarianceModel
from virtual_chassis_odom.errors import OdometryError
from virtual_chassis_odom.joint_input import JointInput, JointSample, SampleRejectedError
from virtual_chassis_odom.kinematics import KinematicTree
from virtual_chassis_odom.metrics import (
    MotionErrors,
    PolarMotion,
    ape_rpe,
    motion_errors,
    polar_motion,
    relative_pose,
    total_error,
)
from virtual_chassis_odom.model import (
    DEFAULT_DELTA,
    DEFAULT_TAU,
    MotionModel,
    OdometryParams,
    VirtualChassisOdometry,
    compose_increments,
    contact_weights,
    odometry_from_joint_trajectory,
    weight_curve,
)
from virtual_chassis_odom.tuning import (
    Trial,
    TrialResult,
    TuningResult,
    evaluate_trials,
    plot_heatmap,
    plot_paths,
    tune,
    tune_options,
)

__all__ = [
    "DEFAULT_DELTA",
    "DEFAULT_TAU",
    "BagTrial",
    "CovarianceModel",
    "JointInput",
    "JointSample",
    "SampleRejectedError",
    "KinematicTree",
    "MotionErrors",
    "MotionModel",
    "OdometryError",
    "OdometryParams",
    "PolarMotion",
    "Trial",
    "TrialResult",
    "TuningResult",
    "VirtualChassisOdometry",
    "VirtualChassisTracker",
    "ape_rpe",
    "compose_increments",
    "contact_weights",
    "evaluate_trials",
    "load_config",
    "motion_errors",
    "odometry_from_joint_trajectory",
    "params_from_config",
    "planar_pose_from_frame",
    "plot_heatmap",
    "plot_paths",
    "polar_motion",
    "read_trial",
    "relative_pose",
    "total_error",
    "tune",
    "tune_options",
    "virtual_chassis_frame",
    "virtual_chassis_frames",
    "weight_curve",
    "write_trial_bag",
]
