"""Where the robot description lives, and typed access to it.

Every other package (planner, driver, odometry, simulator) reads the robots through these
functions, so they agree on joint names, axes and link lengths because they read the same
files. Files are found through the ament index when the package is installed (``colcon
build``), and in the source tree otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import yaml

__all__ = [
    "ROBOTS",
    "DescriptionError",
    "JointLimit",
    "Port",
    "RobotInfo",
    "ServoEntry",
    "ServoMap",
    "actuated_joint_names",
    "joint_limits",
    "load_robot_info",
    "load_servo_map",
    "load_urdf",
    "robot_info_path",
    "servo_map_path",
    "share_directory",
    "urdf_path",
    "urdf_string",
]

PACKAGE = "articulated_description"
ROBOTS = ("snake16", "quadruped")


class DescriptionError(Exception):
    """A robot description file is missing or malformed."""


def share_directory() -> Path:
    """The package's share directory (installed), or its source folder (not installed)."""
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )

        try:
            return Path(get_package_share_directory(PACKAGE))
        except (PackageNotFoundError, OSError):  # not installed, or no AMENT_PREFIX_PATH
            pass
    except ImportError:  # no ament_index_python: a plain Python environment
        pass
    return Path(__file__).resolve().parents[1]


def _check_robot(robot: str) -> None:
    if robot not in ROBOTS:
        raise DescriptionError(f"unknown robot {robot!r}; the description has {', '.join(ROBOTS)}")


def urdf_path(robot: str) -> Path:
    """Path of ``urdf/<robot>.urdf``."""
    _check_robot(robot)
    path = share_directory() / "urdf" / f"{robot}.urdf"
    if not path.is_file():
        raise DescriptionError(f"{path} does not exist; rebuild with `colcon build`")
    return path


def urdf_string(robot: str) -> str:
    """The URDF text, e.g. for a ``robot_description`` parameter."""
    return urdf_path(robot).read_text()


def load_urdf(robot: str):
    """The URDF parsed by ``urdf_parser_py`` (``urdf_parser_py.urdf.Robot``)."""
    from urdf_parser_py.urdf import URDF

    return URDF.from_xml_string(urdf_string(robot))


def actuated_joint_names(robot: str) -> list[str]:
    """Names of the non-fixed joints in the order the URDF lists them."""
    return [j.name for j in load_urdf(robot).joints if j.type != "fixed"]


@dataclass(frozen=True)
class JointLimit:
    """One joint's limits, as the URDF's ``<limit>`` gives them (rad, rad/s, N m)."""

    lower: float
    upper: float
    velocity: float
    effort: float

    def clip(self, q: float) -> float:
        """``q`` inside ``[lower, upper]``."""
        return min(max(q, self.lower), self.upper)


@cache
def joint_limits(robot: str) -> dict[str, JointLimit]:
    """The one source of joint limits: the URDF's, by joint name, in URDF order.

    Planner, driver, simulator and odometry all read these (the servo map carries none), so
    they agree to the last bit: a plan clipped to ``upper`` is accepted by the driver.
    """
    out = {}
    for j in load_urdf(robot).joints:
        if j.type == "fixed":
            continue
        lim = j.limit
        if lim is None or lim.lower is None or lim.upper is None or not lim.velocity:
            raise DescriptionError(f"{robot}: joint {j.name} has no complete <limit> in its URDF")
        limit = JointLimit(
            float(lim.lower), float(lim.upper), float(lim.velocity), float(lim.effort)
        )
        if not (
            all(math.isfinite(x) for x in (limit.lower, limit.upper, limit.velocity))
            and limit.lower < limit.upper
            and limit.velocity > 0
        ):
            raise DescriptionError(f"{robot}: joint {j.name} has invalid limits {limit}")
        out[j.name] = limit
    return out


# --------------------------------------------------------------------------------------------
# Servo map
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Port:
    """A serial bus: its device and baud rate."""

    name: str
    device: str
    baud_rate: int


@dataclass(frozen=True)
class ServoEntry:
    """The servo that drives one joint.

    ``offset_ticks`` and ``direction`` relate the joint angle to the servo's position:
    ticks = centre + direction * joint angle / (rad per tick) + offset_ticks, the centre
    and tick size being the servo model's (the driver's control tables). ``min_rad`` and
    ``max_rad`` are the URDF's limits of the joint (:func:`joint_limits`), filled in when
    the map is loaded: the servo map file carries no limits of its own.
    """

    joint: str
    port: str
    id: int
    model: str
    protocol: float
    offset_ticks: int
    direction: int
    min_rad: float
    max_rad: float


@dataclass(frozen=True)
class ServoMap:
    """All servos of one robot, in joint order, and the ports they sit on."""

    robot: str
    ports: dict[str, Port]
    servos: tuple[ServoEntry, ...]

    @property
    def joint_names(self) -> list[str]:
        return [s.joint for s in self.servos]

    def by_joint(self, joint: str) -> ServoEntry:
        for s in self.servos:
            if s.joint == joint:
                return s
        raise DescriptionError(f"joint {joint!r} has no servo in the {self.robot} servo map")


def servo_map_path(robot: str) -> Path:
    _check_robot(robot)
    return share_directory() / "config" / f"{robot}_servo_map.yaml"


def _read_yaml(path: Path) -> dict:
    if not path.is_file():
        raise DescriptionError(f"{path} does not exist")
    with path.open() as f:
        data = yaml.safe_load(f)
    if not isinstance(data, dict):
        raise DescriptionError(f"{path}: expected a mapping at the top level")
    return data


def parse_servo_map(
    data: dict, robot: str, source: str = "servo map", limits: dict[str, JointLimit] | None = None
) -> ServoMap:
    """Build a :class:`ServoMap` from the YAML structure, checking every field.

    ``limits``: the joints' limits (default: the URDF's, :func:`joint_limits`).
    """
    limits = joint_limits(robot) if limits is None else limits
    try:
        ports = {
            name: Port(name, str(p["device"]), int(p["baud_rate"]))
            for name, p in data["ports"].items()
        }
        servos = []
        for joint, s in data["joints"].items():
            if "min_rad" in s or "max_rad" in s:
                raise DescriptionError(
                    f"{source}: {joint} has min_rad/max_rad; joint limits come from the URDF only"
                )
            if joint not in limits:
                raise DescriptionError(f"{source}: {joint} is not an actuated joint of the URDF")
            entry = ServoEntry(
                joint=joint,
                port=str(s["port"]),
                id=int(s["id"]),
                model=str(s["model"]),
                protocol=float(s["protocol"]),
                offset_ticks=int(s.get("offset_ticks", 0)),
                direction=int(s.get("direction", 1)),
                min_rad=limits[joint].lower,
                max_rad=limits[joint].upper,
            )
            if entry.port not in ports:
                raise DescriptionError(f"{source}: {joint} names unknown port {entry.port!r}")
            if entry.direction not in (1, -1):
                raise DescriptionError(f"{source}: {joint} direction must be 1 or -1")
            if entry.protocol not in (1.0, 2.0):
                raise DescriptionError(f"{source}: {joint} protocol must be 1.0 or 2.0")
            if not (math.isfinite(entry.min_rad) and entry.min_rad < entry.max_rad):
                raise DescriptionError(f"{source}: {joint} needs min_rad < max_rad")
            servos.append(entry)
    except (KeyError, TypeError, ValueError) as exc:
        raise DescriptionError(f"{source}: malformed entry ({exc!r})") from exc
    seen: dict[tuple[str, int], str] = {}
    for s in servos:
        key = (s.port, s.id)
        if key in seen:
            raise DescriptionError(
                f"{source}: id {s.id} on port {s.port} is used by {seen[key]} and {s.joint}"
            )
        seen[key] = s.joint
    return ServoMap(robot=robot, ports=ports, servos=tuple(servos))


@cache
def load_servo_map(robot: str) -> ServoMap:
    """The servo map of ``robot`` (``config/<robot>_servo_map.yaml``)."""
    path = servo_map_path(robot)
    return parse_servo_map(_read_yaml(path), robot, str(path))


# --------------------------------------------------------------------------------------------
# Robot facts that are not URDF: which links are modules and which touch the ground.
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RobotInfo:
    """``module_links``: frames whose origins the virtual chassis averages (module centres).
    ``contact_links``: links that can touch the ground. ``contact_diameter_m``: the rolling
    diameter of a contact element (the snake's module diameter)."""

    robot: str
    module_links: tuple[str, ...]
    contact_links: tuple[str, ...]
    contact_diameter_m: float


def robot_info_path(robot: str) -> Path:
    _check_robot(robot)
    return share_directory() / "config" / f"{robot}.yaml"


@cache
def load_robot_info(robot: str) -> RobotInfo:
    path = robot_info_path(robot)
    data = _read_yaml(path)
    try:
        return RobotInfo(
            robot=robot,
            module_links=tuple(data["module_links"]),
            contact_links=tuple(data["contact_links"]),
            contact_diameter_m=float(data["contact_diameter_m"]),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise DescriptionError(f"{path}: malformed ({exc!r})") from exc
