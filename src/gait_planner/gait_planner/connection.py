"""The local connection ``A(r)`` of paper eq. (1), derived numerically from RFT.

Quasi-static locomotion: at every instant the medium's forces on all contact pieces balance
(net force and torque zero, inertia neglected). For a shape ``r`` and shape velocity ``r_dot``
the body velocity ``xi`` (in the body frame) is the root of the net wrench

    W(xi) = sum_p G_p^T F_p(G_p xi + u_p) = 0,

with ``G_p`` mapping ``xi`` to the piece's velocity in its own frame and ``u_p`` the piece's
velocity from the shape change alone. For the viscous law ``W`` is linear and
``xi = A(r) r_dot`` exactly (a Pfaffian, as GeometricSystemPlotter's
``LowRE_connection_discrete``, here with the sign convention ``xi = +A r_dot``). For the
granular law ``W`` is nonlinear but homogeneous: ``xi(lambda r_dot) = lambda xi(r_dot)``, so the
connection's columns are the body velocities for unit velocity of each shape variable (the
paper's "numerically derived" connection). The granular law derives from a convex dissipation
(see :mod:`gait_planner.rft`), so the balance is the unique minimum of the total dissipation,
found by damped Newton steps on a smoothed version, vectorised over batches of shapes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gait_planner.kinematics import PieceGeometry, PlanarRobot
from gait_planner.rft import ForceLaw

__all__ = ["RFTModel"]


@dataclass
class RFTModel:
    """A planar robot in a medium: body velocities and local connections, batched.

    Attributes
    ----------
    robot : the planar robot (contact elements, kinematics).
    law : force law (:class:`~gait_planner.rft.ViscousRFT` or
        :class:`~gait_planner.rft.GranularRFT`),
        or a mapping from element kind (``"body"``, ``"foot"``) to force laws.
    n_solves : number of force-balance solves (one shape and shape velocity each) so far.
    """

    robot: PlanarRobot
    law: ForceLaw
    eps_rel: float = 1e-4
    n_solves: int = field(default=0)

    def __post_init__(self) -> None:
        self.k = self.robot.piece_coefficients(self.law)  # (P, 3)
        laws = self.law.values() if isinstance(self.law, dict) else [self.law]
        self.linear = all(law.linear for law in laws)

    def geometry(self, q: np.ndarray, contact: np.ndarray | None = None) -> PieceGeometry:
        return self.robot.pieces(q, contact)

    # ----------------------------------------------------------------------------------------
    def _operators(self, g: PieceGeometry, qdot: np.ndarray):
        """Rows ``g0, g1`` (B, P, 3) of ``G_p``, shape-induced velocities ``u`` (B, P, 2) in the
        pieces' frames, and the pieces' rotation rates from the shape change (B, P)."""
        c, s = np.cos(g.angles), np.sin(g.angles)
        px, py = g.points[..., 0], g.points[..., 1]
        g0 = np.stack([c, s, -c * py + s * px], -1)
        g1 = np.stack([-s, c, s * py + c * px], -1)
        vw = np.matmul(g.jac_points, qdot[:, None, :, None])[..., 0]
        u = np.stack([c * vw[..., 0] + s * vw[..., 1], -s * vw[..., 0] + c * vw[..., 1]], -1)
        w_shape = _apply(g.jac_angles, qdot)
        return g0, g1, u, w_shape

    @staticmethod
    def _outer_sum(w: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``sum_p w_p a_p b_p^T`` for (B, P), (B, P, 3), (B, P, 3) -> (B, 3, 3)."""
        return np.matmul((a * w[..., None]).transpose(0, 2, 1), b)

    def body_velocity(
        self,
        q: np.ndarray,
        qdot: np.ndarray,
        contact: np.ndarray | None = None,
        geometry: PieceGeometry | None = None,
    ) -> np.ndarray:
        """Body velocity ``xi`` (B, 3) for shapes ``q`` (B, n) and shape velocities ``qdot`` (B, n).

        ``contact`` (B, E) overrides the lift-joint contact rule. Units: m/s and rad/s in the
        body frame when ``q`` is in rad and ``qdot`` in rad/s.
        """
        q = np.atleast_2d(np.asarray(q, float))
        qdot = np.broadcast_to(np.atleast_2d(np.asarray(qdot, float)), q.shape)
        g = self.geometry(q, contact) if geometry is None else geometry
        self.n_solves += len(q)
        scale = np.linalg.norm(qdot, axis=1)
        safe = np.where(scale > 0, scale, 1.0)
        g0, g1, u, w_shape = self._operators(g, qdot / safe[:, None])
        m = g.active.astype(float)
        kx, ky, kr = (m * self.k[None, :, j] for j in range(3))
        # Linear (viscous-like) system with the law's coefficients: exact for the viscous law,
        # the starting point for the granular one.
        M = self._outer_sum(kx, g0, g0) + self._outer_sum(ky, g1, g1)
        rhs = _weighted_sum(g0, kx * u[..., 0]) + _weighted_sum(g1, ky * u[..., 1])
        M[:, 2, 2] += kr.sum(1)
        rhs[:, 2] += (kr * w_shape).sum(1)
        M += 1e-12 * np.eye(3)
        xi = -np.linalg.solve(M, rhs[..., None])[..., 0]
        if not self.linear:
            xi = self._granular_newton(g0, g1, u, kx, ky, xi)
        return xi * (scale * (scale > 0))[:, None]

    def _granular_newton(self, g0, g1, u, kx, ky, xi):
        """Minimise the smoothed dissipation ``sum_p sqrt(kx^2 vx^2 + ky^2 vy^2 + eps^2)``.

        Its gradient is minus the net wrench, so the minimum is the force balance; it is convex,
        so damped Newton steps (Armijo backtracking) converge from any start. The smoothing is
        reduced in steps (continuation) down to ``eps_rel`` times the typical piece speed.
        The backtracking evaluates only the shapes whose step is not yet accepted: in a batch
        of a design's thousands of shapes a few need halvings where most take the full step.
        """
        active = (kx > 0).sum(1)
        typical = np.sqrt(np.sum((kx > 0)[..., None] * u * u, axis=(1, 2)) / np.maximum(active, 1))
        typical = np.maximum(typical, 1e-9)[:, None]
        kx2, ky2 = kx * kx, ky * ky
        kmean = np.sqrt((kx2 + ky2).sum(1, keepdims=True) / np.maximum(active, 1)[:, None])

        def evaluate(x, eps, rows=slice(None)):
            """Piece speeds (B, P) in their frames and smoothed dissipations, for ``rows``."""
            v0 = _apply(g0[rows], x) + u[rows, :, 0]
            v1 = _apply(g1[rows], x) + u[rows, :, 1]
            phi = np.sqrt(kx2[rows] * v0 * v0 + ky2[rows] * v1 * v1 + eps * eps)
            return v0, v1, phi

        for eps_factor in (0.1, 0.01, 1e-3, self.eps_rel):
            eps = eps_factor * typical * kmean
            for _ in range(5):
                v0, v1, phi = evaluate(xi, eps)
                f0, f1 = kx2 * v0 / phi, ky2 * v1 / phi  # minus the force
                grad = _weighted_sum(g0, f0) + _weighted_sum(g1, f1)
                a = g0 * f0[..., None] + g1 * f1[..., None]
                inv = 1.0 / phi
                H = (
                    self._outer_sum(kx2 * inv, g0, g0)
                    + self._outer_sum(ky2 * inv, g1, g1)
                    - self._outer_sum(inv, a, a)
                ) + 1e-12 * np.eye(3)
                step = -np.linalg.solve(H, grad[..., None])[..., 0]
                D0 = phi.sum(1)
                slope = (grad * step).sum(1)
                t = np.ones(len(xi))
                todo = np.arange(len(xi))  # shapes whose step is not accepted yet
                for _ in range(12):  # Armijo backtracking on the dissipation
                    trial = xi[todo] + t[todo, None] * step[todo]
                    D1 = evaluate(trial, eps[todo], todo)[2].sum(1)
                    todo = todo[D0[todo] + 1e-4 * t[todo] * slope[todo] < D1]
                    if not todo.size:
                        break
                    t[todo] *= 0.5
                t[todo] = 0.0
                xi = xi + t[:, None] * step
        return xi

    # ----------------------------------------------------------------------------------------
    def connection(
        self,
        q: np.ndarray,
        directions: np.ndarray | None = None,
        contact: np.ndarray | None = None,
    ) -> np.ndarray:
        """Local connection: body velocities for unit shape velocities (paper eq. 1).

        Parameters
        ----------
        q : ndarray, shape (B, n)
            Shapes (full joint vectors of the robot).
        directions : ndarray, shape (m, n) or (B, m, n), optional
            Shape-velocity directions (columns of the connection); by default the unit
            velocity of each planar joint.
        contact : ndarray of bool, shape (B, E), optional

        Returns
        -------
        ndarray, shape (B, 3, m): ``A[:, :, j] = xi(q, directions[j])``.
        """
        q = np.atleast_2d(np.asarray(q, float))
        b, n = q.shape
        if directions is None:
            directions = np.eye(n)[self.robot.planar_indices]
        d = np.broadcast_to(directions, (b, *np.shape(directions)[-2:]))
        m_cols = d.shape[1]
        g = self.geometry(q, contact)
        rep = PieceGeometry(
            np.repeat(g.points, m_cols, 0),
            np.repeat(g.angles, m_cols, 0),
            np.repeat(g.jac_points, m_cols, 0),
            np.repeat(g.jac_angles, m_cols, 0),
            np.repeat(g.active, m_cols, 0),
        )
        xi = self.body_velocity(np.repeat(q, m_cols, 0), d.reshape(b * m_cols, n), geometry=rep)
        return xi.reshape(b, m_cols, 3).transpose(0, 2, 1)


# Batched contractions as matmul: numpy's einsum loops these small inner dimensions in C
# without BLAS, 1.5 to 2 times slower here (the design spends most of its time in them).
def _apply(rows: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``sum_i rows[b, p, i] x[b, i]``: (B, P, k), (B, k) -> (B, P)."""
    return np.matmul(rows, x[..., None])[..., 0]


def _weighted_sum(rows: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``sum_p w[b, p] rows[b, p, i]``: (B, P, k), (B, P) -> (B, k)."""
    return np.matmul(w[:, None, :], rows)[:, 0]
