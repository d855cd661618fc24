"""Planar kinematics of robots whose locomotion joints turn about the vertical axis.

A :class:`PlanarRobot` is a tree of links joined by revolute joints about z (planar joints) or
about a horizontal axis (out-of-plane joints; a ``*_lift_joint`` of the quadruped decides whether
the contact elements below it touch the ground: 0 = on the ground, positive = lifted). Contact
elements are rectangles in the ground plane, cut into pieces for RFT; their poses are given in
the body frame (a link-fixed frame chosen as the reference of the body velocity, by default the
centre of the quadruped's middle segment, as GeometricSystemPlotter puts the three-link
swimmer's frame on its middle link).

:meth:`PlanarRobot.from_description` builds the model from the description package's URDF
(joint origins, axes, contact-link box sizes); :func:`three_link_swimmer` builds the classic
swimmer of the geometric-mechanics literature for verification.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from articulated_common import se2

__all__ = [
    "KinematicsError",
    "PlanarJoint",
    "ContactElement",
    "PlanarRobot",
    "PieceGeometry",
    "three_link_swimmer",
]


class KinematicsError(ValueError):
    """The robot cannot be modelled in the plane as asked."""


@dataclass(frozen=True)
class PlanarJoint:
    """A joint: ``origin`` (x, y, yaw) in the parent; ``sign`` +1/-1 about z, 0 out of plane."""

    name: str
    parent: str
    child: str
    origin: tuple[float, float, float]
    sign: float
    actuated: bool = True


@dataclass(frozen=True)
class ContactElement:
    """Rectangle on ``link`` at ``offset`` (x, y, yaw), ``length`` along its x, ``width`` across."""

    name: str
    link: str
    offset: tuple[float, float, float]
    length: float
    width: float
    kind: str = "body"  # "body" or "foot"


@dataclass
class PieceGeometry:
    """Where the RFT pieces are, for a batch of shapes (all in the body frame).

    Attributes
    ----------
    points : ndarray, shape (B, P, 2)
    angles : ndarray, shape (B, P)
    jac_points : ndarray, shape (B, P, 2, n)   d point / d q
    jac_angles : ndarray, shape (B, P, n)      d angle / d q
    active : ndarray of bool, shape (B, P)     piece in contact with the medium
    """

    points: np.ndarray
    angles: np.ndarray
    jac_points: np.ndarray
    jac_angles: np.ndarray
    active: np.ndarray


@dataclass
class PlanarRobot:
    """Planar tree of links with contact elements; joint vector in ``joint_names`` order."""

    name: str
    root: str
    joints: list[PlanarJoint]
    elements: list[ContactElement]
    body_link: str
    body_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pieces_per_element: int = 3
    lift_threshold_rad: float = 0.02
    joint_limits: dict[str, tuple[float, float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.joint_names = [j.name for j in self.joints if j.actuated]
        self._index = {n: i for i, n in enumerate(self.joint_names)}
        by_child = {j.child: j for j in self.joints}
        self._chain: dict[str, list[PlanarJoint]] = {}
        links = {self.root} | {j.child for j in self.joints} | {j.parent for j in self.joints}
        for link in links:
            chain, cur = [], link
            while cur != self.root:
                if cur not in by_child:
                    raise KinematicsError(f"link {cur!r} is not connected to {self.root!r}")
                chain.append(by_child[cur])
                cur = by_child[cur].parent
            self._chain[link] = chain[::-1]
        # Joints parents first: one pass of it gives every link's pose (link_poses).
        self._tree_order = sorted(self.joints, key=lambda j: len(self._chain[j.child]))
        for e in self.elements:
            if e.link not in self._chain:
                raise KinematicsError(f"contact element {e.name!r} sits on unknown link {e.link!r}")
        self.planar_indices = [
            self._index[j.name] for j in self.joints if j.actuated and j.sign != 0.0
        ]
        # The lift joint (out of plane, name contains "lift") above each element, if any.
        self._gates = []
        for e in self.elements:
            gates = [
                self._index[j.name]
                for j in self._chain[e.link]
                if j.actuated and j.sign == 0.0 and "lift" in j.name
            ]
            self._gates.append(gates[0] if gates else -1)

    # ----------------------------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def index(self, joint: str) -> int:
        return self._index[joint]

    @property
    def element_gates(self) -> list[int]:
        """Per contact element, the index of the lift joint gating its contact (-1: none)."""
        return list(self._gates)

    def link_poses(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Every link's pose in the root frame, each (B, 3), for joint vectors ``q`` (B, n).

        One pass down the tree, each joint composed once: the same operations, in the same
        order, as :meth:`link_pose` walking each link's chain from the root (so bit-identical
        to it), without walking the shared part of the chains again for every link."""
        q = np.atleast_2d(q)
        poses = {self.root: np.zeros((len(q), 3))}
        for j in self._tree_order:
            pose = se2.compose(poses[j.parent], np.asarray(j.origin))
            if j.sign != 0.0:
                angle = j.sign * q[:, self._index[j.name]] if j.actuated else 0.0
                pose = se2.compose(
                    pose, np.stack([0 * pose[:, 0], 0 * pose[:, 0], angle + 0 * pose[:, 0]], -1)
                )
            poses[j.child] = pose
        return poses

    def link_pose(self, link: str, q: np.ndarray) -> np.ndarray:
        """Pose of ``link`` in the root frame, shape (B, 3), for joint vectors ``q`` (B, n)."""
        q = np.atleast_2d(q)
        pose = np.zeros((len(q), 3))
        for j in self._chain[link]:
            pose = se2.compose(pose, np.asarray(j.origin))
            if j.sign != 0.0:
                angle = j.sign * q[:, self._index[j.name]] if j.actuated else 0.0
                pose = se2.compose(
                    pose, np.stack([0 * pose[:, 0], 0 * pose[:, 0], angle + 0 * pose[:, 0]], -1)
                )
        return pose

    def body_pose(self, q: np.ndarray) -> np.ndarray:
        """Body frame in the root frame, shape (B, 3)."""
        return se2.compose(self.link_pose(self.body_link, q), np.asarray(self.body_offset))

    def element_poses(self, q: np.ndarray) -> np.ndarray:
        """Element centres in the body frame, shape (B, E, 3)."""
        links = self.link_poses(q)
        body = se2.compose(links[self.body_link], np.asarray(self.body_offset))
        on_links = np.stack([links[e.link] for e in self.elements], axis=1)  # (B, E, 3)
        offsets = np.array([e.offset for e in self.elements], float)  # (E, 3)
        return se2.compose(se2.inverse(body)[:, None, :], se2.compose(on_links, offsets))

    def contact(self, q: np.ndarray) -> np.ndarray:
        """Which elements touch the ground, shape (B, E): lift joint at or below the threshold."""
        q = np.atleast_2d(q)
        cols = []
        for g in self._gates:
            cols.append(np.ones(len(q), bool) if g < 0 else q[:, g] <= self.lift_threshold_rad)
        return np.stack(cols, axis=1)

    def piece_offsets(self) -> np.ndarray:
        """Piece centres along each element's x axis, shape (E, n_pieces)."""
        n = self.pieces_per_element
        s = (np.arange(n) + 0.5) / n - 0.5
        return np.array([e.length * s for e in self.elements])

    def _piece_poses(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        poses = self.element_poses(q)  # (B, E, 3)
        s = self.piece_offsets()  # (E, n)
        c, sn = np.cos(poses[..., 2])[..., None], np.sin(poses[..., 2])[..., None]
        px = poses[..., 0][..., None] + c * s
        py = poses[..., 1][..., None] + sn * s
        b = len(poses)
        pts = np.stack([px, py], -1).reshape(b, -1, 2)
        ang = np.repeat(poses[..., 2], self.pieces_per_element, axis=1)
        return pts, ang

    def pieces(
        self, q: np.ndarray, contact: np.ndarray | None = None, h: float = 1e-6
    ) -> PieceGeometry:
        """RFT pieces for joint vectors ``q`` (B, n); ``contact`` (B, E) overrides the lift rule.

        The Jacobians are central differences over the planar joints (zero for the others).
        """
        q = np.atleast_2d(np.asarray(q, float))
        b, n = q.shape
        planar = self.planar_indices
        # The shapes and their +/- h neighbours of every planar joint in one batch: the
        # kinematics is Python over links, vectorised over the batch, so one call of 2K + 1
        # times the rows costs about what one of the rows costs.
        dq = np.zeros((len(planar), n))
        dq[np.arange(len(planar)), planar] = h
        batch = np.concatenate([q[None], q[None] + dq[:, None], q[None] - dq[:, None]])
        pts_all, ang_all = self._piece_poses(batch.reshape(-1, n))
        pts_all = pts_all.reshape(2 * len(planar) + 1, b, *pts_all.shape[1:])
        ang_all = ang_all.reshape(2 * len(planar) + 1, b, *ang_all.shape[1:])
        pts, ang = pts_all[0], ang_all[0]
        jp = np.zeros((*pts.shape, n))
        ja = np.zeros((*ang.shape, n))
        for i, k in enumerate(planar):
            plus, minus = 1 + i, 1 + len(planar) + i
            jp[..., k] = (pts_all[plus] - pts_all[minus]) / (2 * h)
            ja[..., k] = (ang_all[plus] - ang_all[minus]) / (2 * h)
        c = (
            self.contact(q)
            if contact is None
            else np.broadcast_to(contact, (b, len(self.elements)))
        )
        active = np.repeat(c, self.pieces_per_element, axis=1)
        return PieceGeometry(pts, ang, jp, ja, active)

    def piece_coefficients(self, law) -> np.ndarray:
        """Per-piece force-law coefficients ``(k_x, k_y, k_rot)``, shape (P, 3).

        ``law`` is one force law, or a mapping from element kind (``"body"``, ``"foot"``) to
        force laws (e.g. different sinkage depths).
        """
        laws = law if isinstance(law, dict) else {}
        return np.concatenate(
            [
                laws.get(e.kind, law).coefficients(e.length, e.width, self.pieces_per_element)
                for e in self.elements
            ]
        )

    # ----------------------------------------------------------------------------------------
    @classmethod
    def from_description(
        cls,
        robot: str = "quadruped",
        body_link: str | None = None,
        pieces_per_element: int = 3,
        lift_threshold_rad: float = 0.02,
    ) -> PlanarRobot:
        """The robot of the description package (``articulated_description``), in the plane.

        Contact elements are the description's ``contact_links`` with their collision boxes.
        Only robots whose joints turn about z or lie flat (no roll/pitch in joint origins) can be
        modelled: the quadruped. The snake's joints alternate dorsal and lateral and need 3-D
        contact, which this planar model does not do.
        """
        from articulated_description import load_robot_info, load_urdf

        urdf = load_urdf(robot)
        info = load_robot_info(robot)
        joints = []
        limits = {}
        for j in urdf.joints:
            xyz = j.origin.xyz if j.origin is not None else [0, 0, 0]
            rpy = j.origin.rpy if j.origin is not None else [0, 0, 0]
            if abs(rpy[0]) > 1e-9 or abs(rpy[1]) > 1e-9:
                raise KinematicsError(
                    f"{robot}: joint {j.name} has roll/pitch in its origin; the planar RFT model "
                    "handles robots whose joints turn about z or lift out of plane (the quadruped)"
                )
            actuated = j.type != "fixed"
            sign = 0.0
            if actuated:
                axis = np.asarray(j.axis, float)
                if abs(abs(axis[2]) - 1.0) < 1e-9:
                    sign = float(np.sign(axis[2]))
                limits[j.name] = (j.limit.lower, j.limit.upper, j.limit.velocity)
            joints.append(
                PlanarJoint(j.name, j.parent, j.child, (xyz[0], xyz[1], rpy[2]), sign, actuated)
            )
        elements = []
        for name in info.contact_links:
            link = urdf.link_map[name]
            col = link.collision
            size = col.geometry.size
            off = col.origin.xyz if col.origin is not None else [0, 0, 0]
            kind = "foot" if name.endswith("_foot") else "body"
            elements.append(
                ContactElement(name, name, (off[0], off[1], 0.0), size[0], size[1], kind)
            )
        if body_link is None:
            body_link = (
                "middle_contact"
                if "middle_contact" in urdf.link_map
                else info.module_links[len(info.module_links) // 2]
            )
        return cls(
            name=robot,
            root=urdf.get_root(),
            joints=joints,
            elements=elements,
            body_link=body_link,
            pieces_per_element=pieces_per_element,
            lift_threshold_rad=lift_threshold_rad,
            joint_limits=limits,
        )


def three_link_swimmer(
    link_length: float = 1.0, width: float = 0.1, pieces: int = 8
) -> PlanarRobot:
    """Purcell's three-link swimmer: equal links, joints ``alpha1`` (rear) and ``alpha2`` (front).

    GeometricSystemPlotter's chain convention: links numbered from the rear, ``alpha_i`` is the
    angle of link ``i + 1`` relative to link ``i`` (counter-clockwise positive), so ``alpha1``
    turns the middle link relative to the rear one and ``alpha2`` the front link relative to
    the middle one. The body frame is the middle link's centre, x along it towards the front.
    """
    L = link_length
    joints = [
        # the rear link turns by -alpha1 relative to the middle, about the middle's rear end
        PlanarJoint("alpha1", "middle", "rear_j", (-L / 2, 0.0, 0.0), -1.0),
        PlanarJoint("rear_fixed", "rear_j", "rear", (-L / 2, 0.0, 0.0), 0.0, actuated=False),
        # the front link turns by +alpha2 relative to the middle, about the middle's front end
        PlanarJoint("alpha2", "middle", "front_j", (L / 2, 0.0, 0.0), 1.0),
        PlanarJoint("front_fixed", "front_j", "front", (L / 2, 0.0, 0.0), 0.0, actuated=False),
    ]
    elements = [
        ContactElement("rear", "rear", (0.0, 0.0, 0.0), L, width),
        ContactElement("middle", "middle", (0.0, 0.0, 0.0), L, width),
        ContactElement("front", "front", (0.0, 0.0, 0.0), L, width),
    ]
    return PlanarRobot(
        "three_link", "middle", joints, elements, "middle", pieces_per_element=pieces
    )
