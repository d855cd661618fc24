"""The package's YAML parameter files (``config/<robot>.yaml``), for the node and the tools.

The files are ROS 2 parameter files (``virtual_chassis_odom: ros__parameters: ...``), so the
node loads them as parameters and the CLI tools read the same values.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from articulated_common import Param, ParamError, check_value, defaults
from virtual_chassis_odom.errors import OdometryError
from virtual_chassis_odom.model import OdometryParams

__all__ = [
    "DEFAULTS",
    "NODE_NAME",
    "PARAMS",
    "config_path",
    "load_config",
    "params_file_text",
    "params_from_config",
    "share_directory",
    "with_params",
    "write_params_file",
]

PACKAGE = "virtual_chassis_odom"
NODE_NAME = "virtual_chassis_odom"

#: Every parameter of the node (and of the tools, which read the same YAML), as specs: the node
#: declares them with descriptors (``ros2 param describe``), ``--help`` lists them.
PARAMS: tuple[Param, ...] = (
    Param("robot", "snake16", "articulated_description robot", read_only=True),
    Param("tau", 0.075, "contact threshold tau, m (eq. 9)", range=(1e-6, 10.0)),
    Param("delta", -15.0, "contact-weight curvature delta (eq. 10)", range=(-1000.0, 1000.0)),
    Param(
        "module_diameter",
        0.0,
        "module diameter d, m; 0 = the description's contact_diameter_m",
        range=(0.0, 10.0),
        read_only=True,
    ),
    Param(
        "degenerate_gap",
        0.05,
        "relative singular-value gap treated as degenerate (chassis)",
        range=(0.0, 1.0),
        read_only=True,
    ),
    Param(
        "body_motion",
        "paper",
        "paper (eq. 12, 15) or friction (least dissipation, anisotropic Coulomb)",
        choices=("paper", "friction"),
        read_only=True,
    ),
    Param(
        "friction_ratio",
        2.0,
        "transverse / axial friction k, for body_motion friction",
        range=(1e-3, 1000.0),
    ),
    Param("slip", 1.0, "factor on each step's translation", range=(1e-6, 100.0)),
    Param("slip_yaw", 1.0, "factor on each step's turn", range=(1e-6, 100.0)),
    Param("joint_states_topic", "/joint_states", "sensor_msgs/JointState input", read_only=True),
    Param("odom_topic", "/odom", "nav_msgs/Odometry output", read_only=True),
    Param(
        "imu_topic",
        "",
        "sensor_msgs/Imu of an IMU on the root link for the heading; empty = no IMU (eq. 15)",
        read_only=True,
    ),
    Param(
        "imu_max_age_s",
        0.05,
        "largest gap between an IMU stamp and a joint state's for them to match, s",
        range=(1e-4, 10.0),
        read_only=True,
    ),
    Param("odom_frame", "odom", "frame_id of the odometry", read_only=True),
    Param("chassis_frame", "virtual_chassis", "child_frame_id of the odometry", read_only=True),
    Param("pose_topic", "/mocap/snake16/pose", "ground-truth PoseStamped, for evaluate/tune"),
    Param(
        "truth_topic",
        "",
        "ground-truth PoseStamped to grade the odometry against live (~/grading, "
        "/diagnostics); empty = off",
        read_only=True,
    ),
    Param(
        "truth_max_age_s",
        0.1,
        "largest gap between an odometry stamp and the truth samples graded against it, s",
        range=(1e-4, 10.0),
        read_only=True,
    ),
    Param(
        "sigma_translation_per_m",
        0.10,
        "std of x, y per metre travelled (covariance)",
        range=(0.0, 100.0),
    ),
    Param("sigma_yaw_per_m", 0.35, "std of yaw per metre travelled, rad/m", range=(0.0, 100.0)),
    Param("sigma_yaw_per_rad", 0.7, "std of yaw per radian turned", range=(0.0, 100.0)),
    Param(
        "sigma_degraded_m_per_s",
        0.1,
        "growth of the std of x, y per second with held joints, m/s",
        range=(0.0, 100.0),
    ),
    Param(
        "sigma_degraded_rad_per_s",
        0.2,
        "growth of the std of yaw per second with held joints, rad/s",
        range=(0.0, 100.0),
    ),
    Param(
        "max_clock_skew_s",
        1.0,
        "joint states stamped further than this ahead of the node's clock are refused, s",
        range=(1e-3, 1e7),
    ),
    Param(
        "max_joint_age_s",
        1.0,
        "a joint missing from /joint_states keeps its last value this long (degraded), s; "
        "beyond, no odometry",
        range=(0.0, 60.0),
    ),
    Param(
        "joint_limit_margin_rad",
        0.1,
        "positions outside the URDF joint limits by more than this are refused, rad",
        range=(0.0, 6.3),
    ),
    Param(
        "diagnostics_period_s",
        1.0,
        "period of the /diagnostics status (also sent on every change), s",
        range=(0.05, 60.0),
        read_only=True,
    ),
    Param("warn_period_s", 2.0, "rate limit of repeated warnings, s", range=(0.0, 3600.0)),
)
#: Every parameter with its default (the YAML overrides them).
DEFAULTS: dict[str, object] = defaults(PARAMS)
_SPECS = {p.name: p for p in PARAMS}
# Parameters every rclpy node has, or that QoS overrides add; a dumped file holds them.
_ROS_KEYS = ("use_sim_time", "start_type_description_service")


def share_directory() -> Path:
    """The installed share directory, or the source folder when not installed."""
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(PACKAGE))
    except Exception:  # not installed / no ament index: the source tree
        return Path(__file__).resolve().parents[1]


def config_path(robot: str) -> Path:
    """``config/<robot>.yaml`` of this package."""
    path = share_directory() / "config" / f"{robot}.yaml"
    if not path.is_file():
        raise OdometryError(f"no parameter file {path}; write one like config/snake16.yaml")
    return path


def load_config(source: str | Path) -> dict[str, object]:
    """Parameters from a YAML file path, or from a robot name (its ``config/<robot>.yaml``).

    Returns
    -------
    dict
        :data:`DEFAULTS` updated with the file's ``virtual_chassis_odom.ros__parameters``
        (a ``/virtual_chassis_odom`` section, as ``ros2 param dump`` writes, or ``/**`` is read
        too); unknown keys and values their :data:`PARAMS` spec refuses are an error.
    """
    path = Path(source)
    if not path.suffix:
        path = config_path(str(source))
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise OdometryError(f"cannot read parameter file {path}: {exc}") from exc
    if not isinstance(data, dict):
        raise OdometryError(f"{path} is not a ROS 2 parameter file (a mapping)")
    section = data.get(NODE_NAME) or data.get("/" + NODE_NAME) or data.get("/**") or {}
    params = section.get("ros__parameters", {}) if isinstance(section, dict) else {}
    if not isinstance(params, dict):
        raise OdometryError(f"{path}: ros__parameters is not a mapping")
    unknown = {
        k
        for k in params
        if k not in DEFAULTS and k not in _ROS_KEYS and k.split(".")[0] != "qos_overrides"
    }
    if unknown:
        raise OdometryError(f"{path}: unknown parameters {sorted(unknown)}")
    out = dict(DEFAULTS)
    for name, value in params.items():
        if name in _SPECS:
            try:
                out[name] = check_value(_SPECS[name], value)
            except ParamError as exc:
                raise OdometryError(f"{path}: {exc}") from exc
    return out


def params_from_config(config: dict[str, object]) -> OdometryParams:
    """:class:`OdometryParams` from a parameter dict (``module_diameter`` 0 = description)."""
    diameter = float(config["module_diameter"])
    return OdometryParams(
        robot=str(config["robot"]),
        tau=float(config["tau"]),
        delta=float(config["delta"]),
        diameter=diameter if diameter > 0 else None,
        degenerate_gap=float(config["degenerate_gap"]),
        body_motion=str(config["body_motion"]),
        friction_ratio=float(config["friction_ratio"]),
        slip=float(config["slip"]),
        slip_yaw=float(config["slip_yaw"]),
    )


def with_params(
    config: dict[str, object], params: OdometryParams, imu_topic: str | None = None
) -> dict[str, object]:
    """``config`` with the model's values of ``params`` (and ``imu_topic`` if given).

    The inverse of :func:`params_from_config` for the tuned values: ``tau``, ``delta``,
    ``body_motion``, ``friction_ratio``, ``slip``, ``slip_yaw`` (and ``module_diameter`` if
    ``params.diameter`` is set); every other value is kept.
    """
    out = dict(config)
    out.update(
        robot=params.robot,
        tau=float(params.tau),
        delta=float(params.delta),
        body_motion=params.body_motion,
        friction_ratio=float(params.friction_ratio),
        slip=float(params.slip),
        slip_yaw=float(params.slip_yaw),
        degenerate_gap=float(params.degenerate_gap),
    )
    if params.diameter is not None:
        out["module_diameter"] = float(params.diameter)
    if imu_topic is not None:
        out["imu_topic"] = imu_topic
    return out


def params_file_text(
    config: dict[str, object], node_name: str = NODE_NAME, comment: str = ""
) -> str:
    """A ROS 2 parameter file (``<node_name>: ros__parameters: ...``) of every parameter.

    Every value is checked against its :data:`PARAMS` spec first (the node would refuse the
    file otherwise); floats are written with ``repr`` precision, so the node and
    :func:`load_config` read back exactly these numbers. ``comment`` lines go on top.
    """
    values = {}
    for name, value in config.items():
        if name not in _SPECS:
            continue
        try:
            values[name] = check_value(_SPECS[name], value)
        except ParamError as exc:
            raise OdometryError(f"cannot write {name}: {exc}") from exc
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    body = yaml.safe_dump({node_name: {"ros__parameters": values}}, sort_keys=False)
    return head + body


def write_params_file(
    path: str | Path, config: dict[str, object], node_name: str = NODE_NAME, comment: str = ""
) -> Path:
    """Write :func:`params_file_text` to ``path`` (for ``--params-file``); returns the path."""
    path = Path(path)
    path.write_text(params_file_text(config, node_name, comment))
    return path
