"""Generate the plain URDF of each robot from the numbers below (the only copy of them).

The installed files are plain URDF, committed under ``urdf/``; a test regenerates them and
fails if the committed files drift from this module. Regenerate after a change with::

    python -m articulated_description.generate --write

Conventions (REP 103): metres, kilograms, radians; x forward along the body, z up.
Revolute joints turn the child counter-clockwise about the axis for a positive angle.
"""

from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

__all__ = ["QUADRUPED", "SNAKE", "URDF_GENERATORS", "main", "quadruped_urdf", "snake16_urdf"]

# ---------------------------------------------------------------------------------------------
# Actuator limits, from the ROBOTIS e-manual specification tables.
# AX-12A: stall torque 1.5 N m (12 V, 1.5 A), no-load speed 59 rpm (12 V), weight 54.6 g.
# XL-320: stall torque 0.39 N m (7.4 V, 1.1 A), no-load speed 114 rpm (7.4 V), weight 16.7 g.
# ---------------------------------------------------------------------------------------------
AX12A_TORQUE_NM = 1.5
AX12A_SPEED_RAD_S = 59.0 * 2.0 * math.pi / 60.0
AX12A_MASS_KG = 0.0546
XL320_TORQUE_NM = 0.39
XL320_SPEED_RAD_S = 114.0 * 2.0 * math.pi / 60.0
XL320_MASS_KG = 0.0167


@dataclass(frozen=True)
class SnakeParameters:
    """The 16-DOF snake of Enner, Rollinson and Choset (ICRA 2012).

    Numbers follow the CMU unified modular snake robot (Wright et al., "Design and
    architecture of the unified modular snake robot", ICRA 2012): module length (pitch
    between joint axes) 6.39 cm, diameter 5.08 cm (2 in), range of motion +/-90 degrees,
    mass about 0.15 kg a module. The motion-model paper (section 3.3) quotes the module
    diameter as 5 cm.
    """

    n_modules: int = 16
    pitch_m: float = 0.0639
    diameter_m: float = 0.0508
    module_mass_kg: float = 0.15
    joint_limit_rad: float = math.pi / 2.0
    joint_damping: float = 0.01  # N m s/rad, a small viscous term for simulators
    effort_nm: float = AX12A_TORQUE_NM  # the snake's servo model is the AX-12A (servo map)
    velocity_rad_s: float = AX12A_SPEED_RAD_S


@dataclass(frozen=True)
class QuadrupedParameters:
    """The robot of the hierarchical geometric gait paper (its Fig. 1 and section III-A).

    From the paper: 450 g, about 40 cm long, three body segments joined by an upper-back
    and a lower-back joint (AX-12A servos) in the horizontal plane, four legs on XL-320
    servos (a planar shoulder joint and a lift joint each), leg blocks 24 x 24 x 45 mm,
    body contact blocks 55 x 12 x 45 mm under the segments so the body always touches the
    ground. Segment lengths, widths and the leg offsets are this model's choices (the paper
    gives the overall length only): 14 + 12 + 14 cm = 40 cm.
    """

    front_length_m: float = 0.14
    middle_length_m: float = 0.12
    hind_length_m: float = 0.14
    segment_width_m: float = 0.05
    segment_height_m: float = 0.03
    contact_block_m: tuple[float, float, float] = (0.055, 0.012, 0.045)
    leg_block_m: tuple[float, float, float] = (0.024, 0.024, 0.045)
    shoulder_offset_y_m: float = 0.035  # shoulder axis from the body midline
    shoulder_link_m: float = 0.03  # shoulder axis to lift axis, outward
    total_mass_kg: float = 0.450
    contact_block_mass_kg: float = 0.010
    leg_block_mass_kg: float = 0.0033
    back_limit_rad: float = math.pi / 2.0
    shoulder_limit_rad: float = math.pi / 3.0
    lift_lower_rad: float = 0.0  # foot on the ground
    lift_upper_rad: float = math.pi / 2.0  # foot lifted clear
    joint_damping: float = 0.005


SNAKE = SnakeParameters()
QUADRUPED = QuadrupedParameters()


# ---------------------------------------------------------------------------------------------
# Small URDF writers
# ---------------------------------------------------------------------------------------------
def _f(x: float) -> str:
    # repr() is the shortest text that reads back as the same float: the URDF's limits are
    # then exactly the numbers every package (planner, driver, twin) computes with.
    return repr(float(x))


def _vec(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def _box_inertia(m: float, sx: float, sy: float, sz: float) -> tuple[float, float, float]:
    return (m * (sy**2 + sz**2) / 12, m * (sx**2 + sz**2) / 12, m * (sx**2 + sy**2) / 12)


def _cylinder_x_inertia(m: float, radius: float, length: float) -> tuple[float, float, float]:
    """Solid cylinder whose axis is x."""
    ixx = m * radius**2 / 2
    iyy = m * (3 * radius**2 + length**2) / 12
    return (ixx, iyy, iyy)


class _Urdf:
    def __init__(self, name: str, comment: str) -> None:
        self.root = ET.Element("robot", name=name)
        self.root.append(ET.Comment(comment))
        for colour, rgba in (("module", "0.85 0.45 0.10 1"), ("block", "0.25 0.25 0.25 1")):
            mat = ET.SubElement(self.root, "material", name=colour)
            ET.SubElement(mat, "color", rgba=rgba)

    def comment(self, text: str) -> None:
        assert "--" not in text, "XML comments may not hold a double hyphen"
        self.root.append(ET.Comment(f" {text} "))

    def link(
        self,
        name: str,
        mass: float,
        com: tuple[float, float, float],
        inertia: tuple[float, float, float],
        geometry: ET.Element | None = None,
        geom_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0),
        geom_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0),
        material: str = "module",
    ) -> None:
        link = ET.SubElement(self.root, "link", name=name)
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", xyz=_vec(*com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=_f(mass))
        ixx, iyy, izz = inertia
        ET.SubElement(
            inertial, "inertia", ixx=_f(ixx), ixy="0", ixz="0", iyy=_f(iyy), iyz="0", izz=_f(izz)
        )
        if geometry is None:
            return
        for tag in ("visual", "collision"):
            el = ET.SubElement(link, tag)
            ET.SubElement(el, "origin", xyz=_vec(*geom_xyz), rpy=_vec(*geom_rpy))
            g = ET.SubElement(el, "geometry")
            g.append(geometry)
            if tag == "visual":
                ET.SubElement(el, "material", name=material)

    def joint(
        self,
        name: str,
        kind: str,
        parent: str,
        child: str,
        xyz: tuple[float, float, float],
        rpy: tuple[float, float, float] = (0.0, 0.0, 0.0),
        axis: tuple[float, float, float] | None = None,
        limits: tuple[float, float, float, float] | None = None,
        damping: float | None = None,
    ) -> None:
        j = ET.SubElement(self.root, "joint", name=name, type=kind)
        ET.SubElement(j, "parent", link=parent)
        ET.SubElement(j, "child", link=child)
        ET.SubElement(j, "origin", xyz=_vec(*xyz), rpy=_vec(*rpy))
        if axis is not None:
            ET.SubElement(j, "axis", xyz=_vec(*axis))
        if limits is not None:
            lo, hi, effort, velocity = limits
            ET.SubElement(
                j, "limit", lower=_f(lo), upper=_f(hi), effort=_f(effort), velocity=_f(velocity)
            )
        if damping is not None:
            ET.SubElement(j, "dynamics", damping=_f(damping), friction="0")

    def text(self) -> str:
        ET.indent(self.root, space="  ")
        body = ET.tostring(self.root, encoding="unicode")
        return '<?xml version="1.0"?>\n' + GENERATED_NOTE + body + "\n"


GENERATED_NOTE = (
    "<!-- Generated by articulated_description/generate.py (see its docstring); do not edit. -->\n"
)


def _cylinder(radius: float, length: float) -> ET.Element:
    return ET.Element("cylinder", radius=_f(radius), length=_f(length))


def _box(size: tuple[float, float, float]) -> ET.Element:
    return ET.Element("box", size=_vec(*size))


# ---------------------------------------------------------------------------------------------
# snake16
# ---------------------------------------------------------------------------------------------
def snake16_urdf(p: SnakeParameters = SNAKE) -> str:
    """16 modules in series, one joint in the middle of each.

    Bodies: ``link_00`` is the head half of module 1; ``link_k`` (k = 1..15) runs from joint
    k to joint k+1 (the tail half of module k and the head half of module k+1); ``link_16``
    is the tail half of module 16. Joint k sits at the centre of module k, so module k's
    frame is the frame of ``link_k`` (its origin is the joint k axis). Each link frame has x
    along the backbone toward the tail.

    Joint axes alternate dorsal (odd k, bending in the vertical plane: axis = world y when
    the snake lies straight) and lateral (even k, bending in the ground plane: axis = world
    z), as in the motion-model paper's eq. (1). The alternation is a 90 degree twist about
    the backbone between neighbours (roll -90 degrees into an odd joint's frame, +90 degrees
    into an even one's); every joint turns about its own z axis.
    """
    u = _Urdf(
        "snake16",
        " 16-DOF snake after the CMU unified modular snake (Wright et al., ICRA 2012): pitch "
        f"{p.pitch_m} m, diameter {p.diameter_m} m, about {p.module_mass_kg} kg a module, "
        "joints +/-pi/2 alternating dorsal (odd) and lateral (even). Effort and velocity "
        "limits: AX-12A e-manual (1.5 N m stall torque, 59 rpm no load at 12 V). ",
    )
    r = p.diameter_m / 2
    n = p.n_modules
    for k in range(n + 1):
        length = p.pitch_m / 2 if k in (0, n) else p.pitch_m
        mass = p.module_mass_kg / 2 if k in (0, n) else p.module_mass_kg
        # link_00 extends toward the head (-x from joint 1), the others toward the tail.
        centre = (-length / 2, 0.0, 0.0) if k == 0 else (length / 2, 0.0, 0.0)
        u.link(
            f"link_{k:02d}",
            mass,
            centre,
            _cylinder_x_inertia(mass, r, length),
            _cylinder(r, length),
            geom_xyz=centre,
            geom_rpy=(0.0, math.pi / 2, 0.0),
        )
    for k in range(1, n + 1):
        offset = 0.0 if k == 1 else p.pitch_m
        roll = -math.pi / 2 if k % 2 == 1 else math.pi / 2
        kind = "dorsal" if k % 2 == 1 else "lateral"
        u.comment(f"joint_{k:02d}: {kind}, centre of module {k}")
        u.joint(
            f"joint_{k:02d}",
            "revolute",
            f"link_{k - 1:02d}",
            f"link_{k:02d}",
            xyz=(offset, 0.0, 0.0),
            rpy=(roll, 0.0, 0.0),
            axis=(0.0, 0.0, 1.0),
            limits=(-p.joint_limit_rad, p.joint_limit_rad, p.effort_nm, p.velocity_rad_s),
            damping=p.joint_damping,
        )
    return u.text()


# ---------------------------------------------------------------------------------------------
# quadruped
# ---------------------------------------------------------------------------------------------
LEGS = ("fr", "fl", "hr", "hl")  # front right, front left, hind right, hind left


def quadruped_masses(p: QuadrupedParameters = QUADRUPED) -> dict[str, float]:
    """Mass of each link; the three segments share what the servos and blocks leave of 450 g.

    Each shoulder link carries one XL-320, each leg link one XL-320 and its leg block; the
    two AX-12A sit in the middle segment's ends (counted with the middle segment).
    """
    shoulder = XL320_MASS_KG
    leg = XL320_MASS_KG + p.leg_block_mass_kg
    blocks = 3 * p.contact_block_mass_kg
    rest = p.total_mass_kg - 4 * (shoulder + leg) - blocks - 2 * AX12A_MASS_KG
    lengths = (p.front_length_m, p.middle_length_m, p.hind_length_m)
    share = [rest * length / sum(lengths) for length in lengths]
    return {
        "front_segment": share[0],
        "middle_segment": share[1] + 2 * AX12A_MASS_KG,
        "hind_segment": share[2],
        "contact_block": p.contact_block_mass_kg,
        "shoulder": shoulder,
        "leg": leg,
    }


def quadruped_urdf(p: QuadrupedParameters = QUADRUPED) -> str:
    """Three body segments head to tail, four legs with a shoulder and a lift joint each.

    ``front_segment`` is the root. Each segment's frame lies on its bottom face (the top of
    its contact block); the front segment's at its centre, the middle and hind segments' at
    the back joint that carries them. Back joints turn about z (the horizontal plane):
    ``upper_back_joint`` (alpha_1, front to middle) and ``lower_back_joint`` (alpha_2, middle
    to hind). Legs: ``<leg>_shoulder_joint`` (beta_i) about z at the segment's side, then
    ``<leg>_lift_joint`` about the body axis, pointing +x on the left and -x on the right so
    that a positive angle swings the foot outward and up; 0 puts the foot on the ground.
    Contact links (``*_contact``, ``*_foot``) reach 45 mm below the segment frames, so feet
    and body blocks meet a flat ground together.
    """
    masses = quadruped_masses(p)
    u = _Urdf(
        "quadruped",
        " Quadruped with a long actuated back, after the hierarchical geometric gait paper "
        "(Fig. 1, section III-A): 450 g, ~40 cm, two AX-12A back joints, four legs on "
        "XL-320 servos (shoulder + lift), leg blocks 24x24x45 mm, body contact blocks "
        "55x12x45 mm. Effort/velocity: ROBOTIS e-manual (AX-12A 1.5 N m, 59 rpm; "
        "XL-320 0.39 N m, 114 rpm). ",
    )
    w, h = p.segment_width_m, p.segment_height_m
    segs = (
        ("front", p.front_length_m, 0.0),  # centred on its frame
        ("middle", p.middle_length_m, -p.middle_length_m / 2),  # frame at its front end
        ("hind", p.hind_length_m, -p.hind_length_m / 2),
    )
    for name, length, cx in segs:
        m = masses[f"{name}_segment"]
        u.link(
            f"{name}_segment",
            m,
            (cx, 0.0, h / 2),
            _box_inertia(m, length, w, h),
            _box((length, w, h)),
            geom_xyz=(cx, 0.0, h / 2),
        )
        bx, by, bz = p.contact_block_m
        mb = masses["contact_block"]
        u.link(
            f"{name}_contact",
            mb,
            (0.0, 0.0, -bz / 2),
            _box_inertia(mb, bx, by, bz),
            _box(p.contact_block_m),
            geom_xyz=(0.0, 0.0, -bz / 2),
            material="block",
        )
        u.joint(f"{name}_contact_fixed", "fixed", f"{name}_segment", f"{name}_contact", (cx, 0, 0))
    back = (p.back_limit_rad, AX12A_TORQUE_NM, AX12A_SPEED_RAD_S)
    u.comment("back joints: AX-12A, Protocol 1.0")
    u.joint(
        "upper_back_joint",
        "revolute",
        "front_segment",
        "middle_segment",
        xyz=(-p.front_length_m / 2, 0.0, 0.0),
        axis=(0.0, 0.0, 1.0),
        limits=(-back[0], back[0], back[1], back[2]),
        damping=p.joint_damping,
    )
    u.joint(
        "lower_back_joint",
        "revolute",
        "middle_segment",
        "hind_segment",
        xyz=(-p.middle_length_m, 0.0, 0.0),
        axis=(0.0, 0.0, 1.0),
        limits=(-back[0], back[0], back[1], back[2]),
        damping=p.joint_damping,
    )
    u.comment("legs: XL-320, Protocol 2.0")
    lx, ly, lz = p.leg_block_m
    for leg in LEGS:
        side = 1.0 if leg[1] == "l" else -1.0
        parent = "front_segment" if leg[0] == "f" else "hind_segment"
        x_on_parent = 0.0 if leg[0] == "f" else -p.hind_length_m / 2
        ms, ml = masses["shoulder"], masses["leg"]
        sl = p.shoulder_link_m
        u.link(
            f"{leg}_shoulder",
            ms,
            (0.0, side * sl / 2, 0.0),
            _box_inertia(ms, 0.024, sl, 0.024),
            _box((0.024, sl, 0.024)),
            geom_xyz=(0.0, side * sl / 2, 0.012),
        )
        u.link(
            f"{leg}_foot",
            ml,
            (0.0, 0.0, -lz / 2),
            _box_inertia(ml, lx, ly, lz),
            _box(p.leg_block_m),
            geom_xyz=(0.0, 0.0, -lz / 2),
            material="block",
        )
        u.joint(
            f"{leg}_shoulder_joint",
            "revolute",
            parent,
            f"{leg}_shoulder",
            xyz=(x_on_parent, side * p.shoulder_offset_y_m, 0.0),
            axis=(0.0, 0.0, 1.0),
            limits=(
                -p.shoulder_limit_rad,
                p.shoulder_limit_rad,
                XL320_TORQUE_NM,
                XL320_SPEED_RAD_S,
            ),
            damping=p.joint_damping,
        )
        u.joint(
            f"{leg}_lift_joint",
            "revolute",
            f"{leg}_shoulder",
            f"{leg}_foot",
            xyz=(0.0, side * sl, 0.0),
            axis=(side, 0.0, 0.0),
            limits=(p.lift_lower_rad, p.lift_upper_rad, XL320_TORQUE_NM, XL320_SPEED_RAD_S),
            damping=p.joint_damping,
        )
    return u.text()


URDF_GENERATORS = {"snake16": snake16_urdf, "quadruped": quadruped_urdf}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="write urdf/<robot>.urdf")
    parser.add_argument("--dir", type=Path, default=Path(__file__).resolve().parents[1] / "urdf")
    args = parser.parse_args(argv)
    for robot, make in URDF_GENERATORS.items():
        text = make()
        if args.write:
            path = args.dir / f"{robot}.urdf"
            path.write_text(text)
            print(f"wrote {path}")
        else:
            sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
