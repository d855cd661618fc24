"""The motion model of Enner, Rollinson and Choset (ICRA 2012), equations 3 to 16.

Each step, every contact module's motion in the virtual chassis frame is the translation of
its centre (eq. 3, 4) plus the motion of the point of a rolling sphere of diameter d below
it (eq. 5 to 8). Modules within ``tau`` of the lowest one are taken to touch the ground,
weighted by a curve of curvature ``delta`` (eq. 9 to 11). The body moves by the negated
weighted mean of those motions (eq. 12, z dropped) and turns by the negated weighted mean of
their angular motion about the chassis origin (eq. 13 to 15); the planar step (eq. 16) is
composed into a pose in the ``odom`` frame.

Everything is vectorised over modules and over time: :func:`odometry_from_joint_trajectory`
replays a whole (T, J) joint sequence with batched forward kinematics, batched SVDs and
cumulative sums, and :class:`VirtualChassisOdometry` runs the same functions one step at a
time for online use. Quantities that do not depend on (tau, delta) are computed once per
trial (:func:`step_terms`), so the tuner re-weights them over a whole grid cheaply.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cache

import numpy as np

from articulated_common.se2 import wrap_angle
from virtual_chassis_odom.body_motion import (
    BODY_MOTIONS,
    friction_fit,
    imu_headings,
    module_axes_xy,
)
from virtual_chassis_odom.chassis import (
    DEFAULT_DEGENERATE_GAP,
    VirtualChassisTracker,
    virtual_chassis_frames,
)
from virtual_chassis_odom.errors import OdometryError
from virtual_chassis_odom.kinematics import KinematicTree

__all__ = [
    "DEFAULT_DELTA",
    "DEFAULT_TAU",
    "MotionModel",
    "OdometryParams",
    "StepTerms",
    "VirtualChassisOdometry",
    "body_frame_modules",
    "body_rotation",
    "body_translation",
    "compose_increments",
    "contact_weights",
    "increments_from_terms",
    "module_displacements",
    "moment_directions",
    "odometry_from_joint_trajectory",
    "step_terms",
    "weight_curve",
]

# The paper's Table 2, "Overall" row: tau = 7.5 cm, delta = -15 (SI units here).
DEFAULT_TAU = 0.075
DEFAULT_DELTA = -15.0
_SMALL_DELTA = 1e-6


# ---------------------------------------------------------------------------------------------
# Equations
# ---------------------------------------------------------------------------------------------
def body_frame_modules(
    rotations: np.ndarray, positions: np.ndarray, origin: np.ndarray, chassis: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Module positions a (eq. 3) and orientations R in the virtual chassis frame.

    Parameters
    ----------
    rotations : ndarray, shape (..., M, 3, 3)
        Module orientations in the kinematics' frame.
    positions : ndarray, shape (..., M, 3)
        Module centres in the kinematics' frame.
    origin : ndarray, shape (..., 3)
        Chassis origin.
    chassis : ndarray, shape (..., 3, 3)
        Chassis rotation (columns: its axes).

    Returns
    -------
    a : ndarray, shape (..., M, 3)
        ``chassis^T (p - origin)``, eq. 3.
    R : ndarray, shape (..., M, 3, 3)
        ``chassis^T R_module``.
    """
    ct = np.swapaxes(chassis, -1, -2)[..., None, :, :]
    a = ((positions - origin[..., None, :])[..., None, :] @ chassis[..., None, :, :])[..., 0, :]
    return a, ct @ rotations


def module_displacements(
    a_prev: np.ndarray, r_prev: np.ndarray, a: np.ndarray, r: np.ndarray, diameter: float
) -> np.ndarray:
    """Motion of each module's ground contact point in the body frame, eq. 4 to 8.

    ``Δa = a_t - a_{t-1}`` (eq. 4); ``r = R_t^-1 [0, 0, -d/2]`` (eq. 5);
    ``Ω = R_{t-1}^-1 R_t`` (eq. 6); ``Δb = R_t (Ω r - Ω^-1 r) / 2`` (eq. 7);
    ``Δp = Δa + Δb`` (eq. 8). (Eq. 7 equals ``(ΔR - ΔR^T) c / 2`` with
    ``ΔR = R_t R_{t-1}^T``, ``c = [0, 0, -d/2]``: ``sin φ (k x c)`` for a turn φ about k.)

    Parameters
    ----------
    a_prev, a : ndarray, shape (..., M, 3)
        Module positions in the body frame at t-1 and t.
    r_prev, r : ndarray, shape (..., M, 3, 3)
        Module orientations in the body frame at t-1 and t.
    diameter : float
        Module (rolling sphere) diameter d, m.

    Returns
    -------
    ndarray, shape (..., M, 3)
        Δp, eq. 8.
    """
    delta_a = a - a_prev  # eq. 4
    # Eq. 5-7 with c = [0, 0, -d/2]: R_t Ω r = ΔR c and R_t Ω^-1 r = ΔR^T c, where
    # ΔR = R_t R_{t-1}^T, so Δb = (ΔR c - ΔR^T c) / 2 = -d/4 (ΔR[:, 2] - ΔR[2, :]).
    # (The literal eq. 5-7 is in reference_loop.py; a test checks both agree.)
    delta_r = r @ np.swapaxes(r_prev, -1, -2)
    delta_b = (-0.25 * diameter) * (delta_r[..., :, 2] - delta_r[..., 2, :])  # eq. 7
    return delta_a + delta_b  # eq. 8


def weight_curve(gamma: np.ndarray, delta: float | np.ndarray) -> np.ndarray:
    """Contact weight as a function of the normalised height, eq. 10.

    ``w = (1 - exp(-δ γ)) / (1 - exp(-δ))``, evaluated without overflow for large |δ|
    (δ < 0 as in the paper's Table 2 included) and continuously as δ -> 0, where
    ``w -> γ`` (a second-order series is used for |δ| < 1e-6).

    Parameters
    ----------
    gamma : ndarray, shape (...)
        Eq. 9's γ in [0, 1].
    delta : float or ndarray broadcastable with ``gamma``
        Curvature δ.

    Returns
    -------
    ndarray, shape (...)
        w in [0, 1], with w(0) = 0 and w(1) = 1.
    """
    gamma = np.asarray(gamma, float)
    if np.ndim(delta) == 0:  # one δ: pick the branch once (the online path)
        d = float(delta)
        if abs(d) < _SMALL_DELTA:
            return gamma * (1.0 + 0.5 * d * (1.0 - gamma))
        if d > 0:
            return np.expm1(-d * gamma) / math.expm1(-d)
        return np.exp(-d * (gamma - 1.0)) * (np.expm1(d * gamma) / math.expm1(d))
    delta = np.asarray(delta, float)
    small = np.abs(delta) < _SMALL_DELTA
    dsafe = np.where(small, 1.0, delta)
    with np.errstate(over="ignore", invalid="ignore"):
        # delta > 0: the expm1 ratio is stable. delta < 0: factor out exp(|δ|) first.
        pos = np.expm1(-dsafe * gamma) / np.expm1(-dsafe)
        mag = np.abs(dsafe)
        neg = np.exp(mag * (gamma - 1.0)) * (np.expm1(-mag * gamma) / np.expm1(-mag))
    series = gamma * (1.0 + 0.5 * delta * (1.0 - gamma))
    return np.where(small, series, np.where(delta > 0, pos, neg))


def contact_weights(
    z: np.ndarray, tau: float | np.ndarray, delta: float | np.ndarray
) -> np.ndarray:
    """Normalised ground-contact weights of the modules, eq. 9 to 11.

    ``γ = 1 - (z - z_min) / τ`` where ``z - z_min < τ``, else 0 (eq. 9); ``w`` from
    :func:`weight_curve` (eq. 10); ``ŵ = w / Σ w`` (eq. 11). The lowest module has w = 1,
    so the sum is never zero.

    Parameters
    ----------
    z : ndarray, shape (..., M)
        Module heights in the body frame (or heights above the lowest module).
    tau : float or ndarray
        Threshold τ, m (> 0); an array broadcasts against ``z[..., :1]`` for grids.
    delta : float or ndarray
        Curvature δ.

    Returns
    -------
    ndarray, shape broadcast of (..., M)
        ŵ, summing to 1 over the last axis.
    """
    z = np.asarray(z, float)
    height = z - z.min(axis=-1, keepdims=True)
    tau = np.asarray(tau, float)
    gamma = np.clip(1.0 - height / tau, 0.0, None)  # eq. 9 (zero at and beyond τ)
    w = weight_curve(gamma, delta)  # eq. 10
    return w / w.sum(axis=-1, keepdims=True)  # eq. 11


def body_translation(w_hat: np.ndarray, delta_p: np.ndarray) -> np.ndarray:
    """Body translation, eq. 12: ``Δm = -Σ ŵ Δp``.

    Parameters
    ----------
    w_hat : ndarray, shape (..., M)
    delta_p : ndarray, shape (..., M, k)
        Module motions (k = 3, or 2 for their x, y only).

    Returns
    -------
    ndarray, shape (..., k)
        Δm; the planar model keeps its x, y (eq. 16).
    """
    return -np.einsum("...m,...mk->...k", w_hat, delta_p)


def moment_directions(a: np.ndarray) -> np.ndarray:
    """Unit moment vectors over the distance to the origin, eq. 13 and 14: ``d̄ / ||a||``.

    ``d = [0, 0, 1] x a`` (eq. 13), ``d̄ = d / ||d||`` (eq. 14). A module on the z axis has
    no moment arm; its entry is 0.

    Parameters
    ----------
    a : ndarray, shape (..., M, 3)
        Module positions in the body frame.

    Returns
    -------
    ndarray, shape (..., M, 3)
    """
    d = np.zeros_like(a)  # eq. 13: [0, 0, 1] x a = (-a_y, a_x, 0)
    d[..., 0] = -a[..., 1]
    d[..., 1] = a[..., 0]
    norm_d2 = d[..., 0] ** 2 + d[..., 1] ** 2
    norm_a2 = norm_d2 + a[..., 2] ** 2
    ok = norm_d2 > 1e-24
    scale = np.where(ok, 1.0 / np.sqrt(np.where(ok, norm_d2 * norm_a2, 1.0)), 0.0)
    return d * scale[..., None]  # eq. 14, divided by ||a|| for eq. 15


def body_rotation(w_hat: np.ndarray, delta_p: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Body rotation about the chassis origin, eq. 15: ``Δθ = -Σ ŵ (Δp · d̄) / ||a||``.

    Parameters
    ----------
    w_hat : ndarray, shape (..., M)
    delta_p : ndarray, shape (..., M, 3)
    a : ndarray, shape (..., M, 3)
        Module positions at time t in the body frame.

    Returns
    -------
    ndarray, shape (...)
        Δθ, rad.
    """
    tangential = np.einsum("...mk,...mk->...m", delta_p, moment_directions(a))
    return -np.einsum("...m,...m->...", w_hat, tangential)


def compose_increments(increments: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
    """Compose planar steps (eq. 16) into poses: ``P_t = P_{t-1} T_t``.

    ``T_t`` translates by (Δm_x, Δm_y) in the body frame at t-1 and turns by Δθ, so
    ``θ_t = θ_0 + Σ Δθ`` and ``x_t = x_0 + Σ R(θ_{k-1}) Δm_k`` (cumulative sums, no loop).

    Parameters
    ----------
    increments : ndarray, shape (..., S, 3)
        (Δm_x, Δm_y, Δθ) per step.
    start : ndarray, shape (..., 3), optional
        Initial pose (x, y, yaw); zero by default.

    Returns
    -------
    ndarray, shape (..., S + 1, 3)
        Poses (x, y, yaw) with yaw unwrapped (a total turn, not wrapped to (-pi, pi]).
    """
    increments = np.asarray(increments, float)
    batch = increments.shape[:-2]
    start = np.zeros((*batch, 3)) if start is None else np.broadcast_to(start, (*batch, 3))
    theta = start[..., None, 2] + np.concatenate(
        [np.zeros((*batch, 1)), np.cumsum(increments[..., 2], axis=-1)], axis=-1
    )
    c, s = np.cos(theta[..., :-1]), np.sin(theta[..., :-1])
    dx = c * increments[..., 0] - s * increments[..., 1]
    dy = s * increments[..., 0] + c * increments[..., 1]
    zero = np.zeros((*batch, 1))
    x = start[..., None, 0] + np.concatenate([zero, np.cumsum(dx, axis=-1)], axis=-1)
    y = start[..., None, 1] + np.concatenate([zero, np.cumsum(dy, axis=-1)], axis=-1)
    return np.stack([x, y, theta], axis=-1)


def _compose_one(pose: np.ndarray, increment: np.ndarray) -> np.ndarray:
    """One step of :func:`compose_increments` (same arithmetic, scalar maths)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    dx, dy, dtheta = (float(v) for v in increment)
    return np.array([pose[0] + (c * dx - s * dy), pose[1] + (s * dx + c * dy), pose[2] + dtheta])


@dataclass(frozen=True)
class StepTerms:
    """The parts of eq. 8 to 15 that do not depend on (τ, δ), for S steps and M modules.

    Attributes
    ----------
    delta_p_xy : ndarray, shape (S, M, 2)
        x, y of Δp (eq. 8).
    tangential : ndarray, shape (S, M)
        ``(Δp · d̄) / ||a||`` of eq. 15.
    z : ndarray, shape (S, M)
        Module heights in the body frame at t (eq. 9).
    c_xy : ndarray, shape (S, M, 2), optional
        x, y of the contact modules at the step's mid-point (``body_motion="friction"``).
    axis_xy : ndarray, shape (S, M, 2), optional
        Unit axial directions of the modules in x-y (``body_motion="friction"``).
    """

    delta_p_xy: np.ndarray
    tangential: np.ndarray
    z: np.ndarray
    c_xy: np.ndarray | None = None
    axis_xy: np.ndarray | None = None


def step_terms(a: np.ndarray, r: np.ndarray, diameter: float) -> StepTerms:
    """Per-step terms of a body-frame module sequence (eq. 4 to 8, 13, 14).

    Parameters
    ----------
    a : ndarray, shape (T, M, 3)
        Module positions in the body frame (eq. 3).
    r : ndarray, shape (T, M, 3, 3)
        Module orientations in the body frame.
    diameter : float
        Module diameter d, m.

    Returns
    -------
    StepTerms
        For the S = T - 1 steps.
    """
    return _terms(a[:-1], r[:-1], a[1:], r[1:], diameter)


def _terms(
    a_prev: np.ndarray,
    r_prev: np.ndarray,
    a: np.ndarray,
    r: np.ndarray,
    diameter: float,
) -> StepTerms:
    delta_p = module_displacements(a_prev, r_prev, a, r, diameter)
    tangential = np.einsum("...mk,...mk->...m", delta_p, moment_directions(a))
    mid = 0.5 * (a_prev + a)
    return StepTerms(
        delta_p[..., :2],
        tangential,
        a[..., 2],
        c_xy=mid[..., :2],
        axis_xy=module_axes_xy(mid),
    )


def increments_from_terms(
    terms: StepTerms, tau: float, delta: float, options: OdometryParams | None = None
) -> np.ndarray:
    """Planar steps (Δm_x, Δm_y, Δθ) from precomputed terms, eq. 9 to 12 and 15.

    Parameters
    ----------
    terms : StepTerms
        S steps (or any batch shape in place of S).
    tau, delta : float
        Contact threshold (m) and curvature.
    options : OdometryParams, optional
        Its ``body_motion``, ``friction_ratio``, ``slip`` and ``slip_yaw`` (see
        :mod:`virtual_chassis_odom.body_motion`); None is the paper's model.

    Returns
    -------
    ndarray, shape (S, 3)
    """
    motion = "paper" if options is None else options.body_motion
    w_hat = contact_weights(terms.z, tau, delta)  # eq. 9-11
    if motion == "paper":
        dm = body_translation(w_hat, terms.delta_p_xy)  # eq. 12, x and y
        dtheta = -np.einsum("...m,...m->...", w_hat, terms.tangential)  # eq. 15
        out = np.concatenate([dm, dtheta[..., None]], axis=-1)
    else:
        out = friction_fit(
            w_hat, terms.delta_p_xy, terms.c_xy, terms.axis_xy, options.friction_ratio
        )
    if options is not None and (options.slip != 1.0 or options.slip_yaw != 1.0):
        out = out * np.array([options.slip, options.slip, options.slip_yaw])
    return out


# ---------------------------------------------------------------------------------------------
# Robot set-up
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class OdometryParams:
    """Parameters of the motion model.

    Attributes
    ----------
    robot : str
        A robot of ``articulated_description`` (``snake16``, ``quadruped``).
    tau : float
        Contact threshold τ, m (the paper's Table 2 gives cm: 7.5 cm = 0.075 m).
    delta : float
        Contact-weight curvature δ (negative: steeper, see eq. 10).
    diameter : float or None
        Module diameter d, m; None takes the description's ``contact_diameter_m``.
    module_links, contact_links : tuple of str or None
        Links whose origins define the chassis, and the contact modules; None takes the
        description's lists. The first module link is the head (x points toward it).
    degenerate_gap : float
        Relative singular-value gap below which chassis axes are treated as degenerate.
    body_motion : {"paper", "friction"}
        Body motion from the contacts: eq. 12 and 15 (the paper), or the motion of least
        dissipation under anisotropic Coulomb friction (:mod:`.body_motion`).
    friction_ratio : float
        Transverse / axial friction coefficient ratio k for ``body_motion="friction"``.
    slip, slip_yaw : float
        Factors on every step's translation and turn (1 = the paper).
    """

    robot: str = "snake16"
    tau: float = DEFAULT_TAU
    delta: float = DEFAULT_DELTA
    diameter: float | None = None
    module_links: tuple[str, ...] | None = None
    contact_links: tuple[str, ...] | None = None
    degenerate_gap: float = DEFAULT_DEGENERATE_GAP
    body_motion: str = "paper"
    friction_ratio: float = 2.0
    slip: float = 1.0
    slip_yaw: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.tau) and self.tau > 0):
            raise OdometryError(f"tau must be a positive distance in metres, got {self.tau}")
        if not math.isfinite(self.delta):
            raise OdometryError(f"delta must be finite, got {self.delta}")
        if self.diameter is not None and not (math.isfinite(self.diameter) and self.diameter > 0):
            raise OdometryError(f"diameter must be positive (m) or None, got {self.diameter}")
        if not (0 <= self.degenerate_gap < 1):
            raise OdometryError(f"degenerate_gap must lie in [0, 1), got {self.degenerate_gap}")
        if self.body_motion not in BODY_MOTIONS:
            raise OdometryError(
                f"body_motion must be one of {BODY_MOTIONS}, got {self.body_motion!r}"
            )
        for name in ("friction_ratio", "slip", "slip_yaw"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise OdometryError(f"{name} must be positive and finite, got {value}")

    @property
    def is_paper(self) -> bool:
        """Whether the options are the paper's model (no option of :mod:`.body_motion`)."""
        return self.body_motion == "paper" and self.slip == 1.0 and self.slip_yaw == 1.0

    def with_weights(self, tau: float, delta: float) -> OdometryParams:
        return replace(self, tau=tau, delta=delta)


@dataclass(frozen=True, eq=False)
class MotionModel:
    """A robot's kinematics with its module and contact links, for the motion model.

    Build with :meth:`from_params`. ``joint_names`` is the layout of joint vectors.
    """

    tree: KinematicTree
    module_index: np.ndarray
    contact_index: np.ndarray
    diameter: float
    degenerate_gap: float
    module_links: tuple[str, ...] = field(default=())
    contact_links: tuple[str, ...] = field(default=())

    @classmethod
    def from_params(cls, params: OdometryParams) -> MotionModel:
        tree = _tree(params.robot)
        modules, contacts, diameter = params.module_links, params.contact_links, params.diameter
        if modules is None or contacts is None or diameter is None:
            from articulated_description import DescriptionError, load_robot_info

            try:
                info = load_robot_info(params.robot)
            except DescriptionError as exc:
                raise OdometryError(str(exc)) from exc
            modules = info.module_links if modules is None else modules
            contacts = info.contact_links if contacts is None else contacts
            diameter = info.contact_diameter_m if diameter is None else diameter
        if len(modules) < 3:
            raise OdometryError(f"the chassis needs >= 3 module links, got {modules}")
        return cls(
            tree=tree,
            module_index=tree.link_indices(modules),
            contact_index=tree.link_indices(contacts),
            diameter=float(diameter),
            degenerate_gap=params.degenerate_gap,
            module_links=tuple(modules),
            contact_links=tuple(contacts),
        )

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.tree.joint_names

    def body_frame_sequence(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Contact modules in the continuous chassis frame for a joint sequence.

        Parameters
        ----------
        q : ndarray, shape (T, J)

        Returns
        -------
        a : ndarray, shape (T, M, 3)
        R : ndarray, shape (T, M, 3, 3)
        """
        a, r, _ = self.chassis_sequence(q)
        return a, r

    def chassis_sequence(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`body_frame_sequence` and the chassis rotations in the root link's frame.

        Returns
        -------
        a : ndarray, shape (T, M, 3)
        R : ndarray, shape (T, M, 3, 3)
        chassis : ndarray, shape (T, 3, 3)
            Chassis axes (columns) in the root link's (the FK base's) frame.
        """
        rot, pos = self.tree.forward(q)
        origin, chassis = virtual_chassis_frames(
            pos[:, self.module_index], degenerate_gap=self.degenerate_gap
        )
        a, r = body_frame_modules(
            rot[:, self.contact_index], pos[:, self.contact_index], origin, chassis
        )
        return a, r, chassis

    def terms(self, q: np.ndarray) -> StepTerms:
        """:class:`StepTerms` of a joint sequence (T, J): everything but the weights."""
        a, r = self.body_frame_sequence(np.asarray(q, float))
        return step_terms(a, r, self.diameter)

    def robot_length(self) -> float:
        """Span of the module positions with all joints at zero (the snake's length), m."""
        _, pos = self.tree.forward(np.zeros(self.tree.n_joints), self.module_index)
        span = pos.max(axis=0) - pos.min(axis=0)
        return float(np.linalg.norm(span))


@cache
def _tree(robot: str) -> KinematicTree:
    return KinematicTree.from_robot(robot)


def _check_sequence(q: np.ndarray, n_joints: int) -> np.ndarray:
    q = np.asarray(q, float)
    if q.ndim != 2 or q.shape[1] != n_joints:
        raise OdometryError(f"joint positions must have shape (T, {n_joints}), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise OdometryError("joint positions contain NaN or infinity; drop those samples first")
    return q


def odometry_from_joint_trajectory(
    q: np.ndarray,
    params: OdometryParams | None = None,
    model: MotionModel | None = None,
    imu_rotations: np.ndarray | None = None,
) -> np.ndarray:
    """Offline replay: the odometry of a whole joint-angle sequence.

    Parameters
    ----------
    q : ndarray, shape (T, J)
        Joint positions in the URDF's joint order (``MotionModel.joint_names``).
    params : OdometryParams, optional
        Model parameters (defaults: snake16, the paper's overall τ and δ).
    model : MotionModel, optional
        A prebuilt model for ``params`` (saves rebuilding it for many trials).
    imu_rotations : ndarray, shape (T, 3, 3), optional
        Orientation of the root link in the world (z up) at the same samples, from an IMU;
        when given, the heading increments come from it (:func:`.body_motion.imu_headings`)
        instead of eq. 15 (``slip_yaw`` is then not applied). A row of NaN (no IMU sample
        near that joint sample) gives eq. 15's step on both sides of it, as the node does.

    Returns
    -------
    ndarray, shape (T, 3)
        Poses (x, y, yaw) of the virtual chassis in the ``odom`` frame (the first chassis
        frame, projected on the ground plane); ``poses[0] = 0``, yaw unwrapped.
    """
    params = OdometryParams() if params is None else params
    model = MotionModel.from_params(params) if model is None else model
    q = _check_sequence(q, model.tree.n_joints)
    if len(q) == 0:
        return np.zeros((0, 3))
    a, r, chassis = model.chassis_sequence(q)
    terms = step_terms(a, r, model.diameter)
    inc = increments_from_terms(terms, params.tau, params.delta, params)
    if imu_rotations is not None:
        imu_rotations = np.asarray(imu_rotations, float)
        if imu_rotations.shape != (len(q), 3, 3):
            raise OdometryError(f"imu_rotations must have shape ({len(q)}, 3, 3)")
        inc[:, 2] = _imu_increments(imu_rotations, chassis, inc[:, 2])
    return compose_increments(inc)


def _imu_increments(
    imu_rotations: np.ndarray, chassis: np.ndarray, fallback: np.ndarray
) -> np.ndarray:
    """Heading steps from the IMU where both ends have an orientation, else ``fallback``.

    A sample whose IMU rotation is NaN (no IMU sample near it, as the node's
    ``ImuOrientationBuffer.rotation_for`` returning None) gives eq. 15's step on both of its
    sides, as :meth:`VirtualChassisOdometry.update` does online; the step is the wrapped
    difference of the headings, the online formula.
    """
    ok = np.isfinite(imu_rotations).all(axis=(1, 2))
    if ok.all():
        return np.diff(imu_headings(imu_rotations, chassis))
    rw = np.where(ok[:, None, None], imu_rotations, np.eye(3)) @ chassis
    heading = np.arctan2(rw[:, 1, 0], rw[:, 0, 0])
    step = wrap_angle(np.diff(heading))
    both = ok[1:] & ok[:-1]
    return np.where(both, step, fallback)


class VirtualChassisOdometry:
    """Online odometry: one joint vector in, the chassis pose in the ``odom`` frame out.

    Parameters
    ----------
    robot : str
        ``articulated_description`` robot name.
    tau, delta : float
        Contact threshold (m) and curvature (eq. 9, 10).
    diameter : float, optional
        Module diameter (m); the description's ``contact_diameter_m`` by default.
    params : OdometryParams, optional
        All parameters at once (overrides the others).

    Notes
    -----
    The first update fixes the odometry frame: the first chassis frame, with z toward the
    root link's z (the robot is assumed to start upright, as the paper does). :meth:`reset`
    puts the pose back to zero but keeps tracking the shape, so the chassis stays continuous.
    :meth:`restart` forgets everything (the node's ``~/reset``).
    """

    def __init__(
        self,
        robot: str = "snake16",
        tau: float = DEFAULT_TAU,
        delta: float = DEFAULT_DELTA,
        diameter: float | None = None,
        *,
        params: OdometryParams | None = None,
    ) -> None:
        self.params = (
            OdometryParams(robot=robot, tau=tau, delta=delta, diameter=diameter)
            if params is None
            else params
        )
        self.model = MotionModel.from_params(self.params)
        self._tracker = VirtualChassisTracker(degenerate_gap=self.params.degenerate_gap)
        self._a: np.ndarray | None = None
        self._r: np.ndarray | None = None
        self._heading: float | None = None
        self.pose = np.zeros(3)
        self.increment = np.zeros(3)
        self.stamp_ns: int | None = None
        self.distance = 0.0  # path length travelled since the last reset, m
        self.turned = 0.0  # sum of |Δθ| since the last reset, rad
        self.chassis_origin = np.zeros(3)
        self.chassis_rotation = np.eye(3)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.model.joint_names

    def update(
        self,
        joint_positions: np.ndarray,
        stamp_ns: int | None = None,
        imu_rotation: np.ndarray | None = None,
    ) -> np.ndarray:
        """Advance by one joint sample.

        Parameters
        ----------
        joint_positions : ndarray, shape (J,)
            In :attr:`joint_names` order.
        stamp_ns : int, optional
            Time of the sample, ns (kept in :attr:`stamp_ns`; must not go backwards).
        imu_rotation : ndarray, shape (3, 3), optional
            The root link's orientation in the world (an IMU's, z up) at this sample; with
            it and the previous sample's, the heading increment comes from the IMU.

        Returns
        -------
        ndarray, shape (3,)
            The pose (x, y, yaw), yaw unwrapped; a copy.
        """
        q = np.asarray(joint_positions, float)
        if q.shape != (self.model.tree.n_joints,):
            raise OdometryError(
                f"expected {self.model.tree.n_joints} joint positions in the order "
                f"{', '.join(self.joint_names)}, got shape {q.shape}"
            )
        if not np.all(np.isfinite(q)):
            raise OdometryError("joint positions contain NaN or infinity")
        if stamp_ns is not None and self.stamp_ns is not None and stamp_ns < self.stamp_ns:
            raise OdometryError(f"time went backwards: {stamp_ns} ns < {self.stamp_ns} ns")
        m = self.model
        rot, pos = m.tree.forward(q)
        origin, chassis = self._tracker.update(pos[m.module_index])
        a, r = body_frame_modules(rot[m.contact_index], pos[m.contact_index], origin, chassis)
        heading = None
        if imu_rotation is not None:
            rw = np.asarray(imu_rotation, float) @ chassis
            heading = math.atan2(rw[1, 0], rw[0, 0])
        if self._a is None:
            self.increment = np.zeros(3)
        else:
            p = self.params
            terms = _terms(self._a, self._r, a, r, m.diameter)
            self.increment = increments_from_terms(terms, p.tau, p.delta, p)
            if heading is not None and self._heading is not None:
                self.increment[2] = wrap_angle(heading - self._heading)
            self.pose = _compose_one(self.pose, self.increment)
            self.distance += math.hypot(self.increment[0], self.increment[1])
            self.turned += abs(float(self.increment[2]))
        self._a, self._r = a, r
        self._heading = heading
        self.chassis_origin, self.chassis_rotation = origin, chassis
        if stamp_ns is not None:
            self.stamp_ns = int(stamp_ns)
        return self.pose.copy()

    def restart(self) -> None:
        """Forget everything: pose, stamp, shape tracking; the next sample is a first one."""
        self._tracker = VirtualChassisTracker(degenerate_gap=self.params.degenerate_gap)
        self._a = self._r = None
        self._heading = None
        self.stamp_ns = None
        self.chassis_origin = np.zeros(3)
        self.chassis_rotation = np.eye(3)
        self.reset()

    def reset(self) -> None:
        """Put the pose back to (0, 0, 0); the shape tracking (chassis continuity) is kept."""
        self.pose = np.zeros(3)
        self.increment = np.zeros(3)
        self.distance = 0.0
        self.turned = 0.0
