"""Lab-frame kinematics on SE(3) (docs/model.md §4): quaternions, the exact exponential map and a
fourth-order Magnus (Lie-group) step, and the long-time limit of a periodic screw motion.

The body frame ``E`` evolves by ``dE/dt = E [Ω]×`` (Ω in body components) and the body origin by
``dx/dt = E U``; as a group element ``g = (E, x)`` this is ``dg/dt = g ξ^`` with the body twist
``ξ = (U, Ω)``. Rotations are kept as unit quaternions ``(w, x, y, z)``; every step multiplies by
an exact exponential, so orientations stay orthonormal to round-off.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Pose",
    "quat_multiply",
    "quat_to_matrix",
    "matrix_to_quat",
    "quat_from_rotvec",
    "se3_exp",
    "twist_bracket",
    "magnus_step",
    "GAUSS",
    "rkmk_step",
    "rkmk_steps",
    "screw_mean_velocity",
    "rotation_z",
    "cross",
]


def _floats(v) -> list[float]:
    """The components of a small vector as Python floats (scalar arithmetic on them is several
    times cheaper than numpy's on a handful of numbers)."""
    return np.asarray(v, float).tolist()


@dataclass(frozen=True)
class Pose:
    """Lab pose of the body frame: position ``x`` and unit quaternion ``q = (w, x, y, z)``."""

    x: np.ndarray
    q: np.ndarray

    @classmethod
    def identity(cls) -> Pose:
        """Body frame at the lab origin, aligned with the lab axes."""
        return cls(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))

    @property
    def rotation(self) -> np.ndarray:
        """The frame ``E = [e_x e_y e_z]`` as a 3×3 rotation matrix."""
        return quat_to_matrix(self.q)

    def compose(self, dx: np.ndarray, dq: np.ndarray) -> Pose:
        """``g · (dq, dx)``: a body-frame increment applied on the right."""
        q = quat_multiply(self.q, dq)
        return Pose(self.x + quat_to_matrix(self.q) @ dx, q / math.sqrt(float(q @ q)))


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p ⊗ q`` of quaternions (w, x, y, z)."""
    pw, px, py, pz = _floats(p)
    qw, qx, qy, qz = _floats(q)
    return np.array([
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ])


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = _floats(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z, with w ≥ 0) of a rotation matrix (Shepperd's method)."""
    tr = np.trace(m)
    k = int(np.argmax([tr, m[0, 0], m[1, 1], m[2, 2]]))
    if k == 0:
        w = math.sqrt(1 + tr) / 2
        q = np.array([w, (m[2, 1] - m[1, 2]) / (4 * w), (m[0, 2] - m[2, 0]) / (4 * w),
                      (m[1, 0] - m[0, 1]) / (4 * w)])
    else:
        i, j, m2 = (k - 1), k % 3, (k + 1) % 3
        v = np.zeros(3)
        v[i] = math.sqrt(max(0.0, 1 + m[i, i] - m[j, j] - m[m2, m2])) / 2
        v[j] = (m[j, i] + m[i, j]) / (4 * v[i])
        v[m2] = (m[m2, i] + m[i, m2]) / (4 * v[i])
        w = (m[m2, j] - m[j, m2]) / (4 * v[i])
        q = np.array([w, *v])
    q = q / np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def quat_from_rotvec(w: np.ndarray) -> np.ndarray:
    """``exp`` of a rotation vector as a unit quaternion."""
    x, y, z = _floats(w)
    theta = math.sqrt(x * x + y * y + z * z)
    half = theta / 2
    scale = 0.5 - theta**2 / 48 if theta < 1e-6 else math.sin(half) / theta
    return np.array([math.cos(half), scale * x, scale * y, scale * z])


def rotation_z(angle: float) -> np.ndarray:
    """Rotation matrix about z by ``angle``."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` of two 3-vectors (np.cross costs ~10× more for a single pair)."""
    a0, a1, a2 = _floats(a)
    b0, b1, b2 = _floats(b)
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def se3_exp(twist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact SE(3) exponential of a body twist ``(u, w)``: returns ``(dx, dq)`` with
    ``dx = V u``, ``V = I + (1 - cos θ)/θ² W + (θ - sin θ)/θ³ W²`` and ``dq = exp(w)``."""
    u, w = np.asarray(twist[:3], float), np.asarray(twist[3:], float)
    theta = math.sqrt(float(w @ w))
    if theta < 1e-5:
        b = 0.5 - theta**2 / 24
        c = 1 / 6 - theta**2 / 120
    else:
        b = (1 - math.cos(theta)) / theta**2
        c = (theta - math.sin(theta)) / theta**3
    wu = cross(w, u)
    dx = u + b * wu + c * cross(w, wu)
    return dx, quat_from_rotvec(w)


def twist_bracket(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Lie bracket of se(3) twists ``(u, w)``: ``[a, b] = (w_a × u_b - w_b × u_a, w_a × w_b)``."""
    au0, au1, au2, aw0, aw1, aw2 = _floats(a)
    bu0, bu1, bu2, bw0, bw1, bw2 = _floats(b)
    return np.array([aw1 * bu2 - aw2 * bu1 - bw1 * au2 + bw2 * au1,
                     aw2 * bu0 - aw0 * bu2 - bw2 * au0 + bw0 * au2,
                     aw0 * bu1 - aw1 * bu0 - bw0 * au1 + bw1 * au0,
                     aw1 * bw2 - aw2 * bw1, aw2 * bw0 - aw0 * bw2, aw0 * bw1 - aw1 * bw0])


_G1 = 0.5 - math.sqrt(3) / 6
_G2 = 0.5 + math.sqrt(3) / 6
#: The two Gauss points of a step, as fractions of it (where :func:`magnus_step` evaluates).
GAUSS = (_G1, _G2)


def magnus_step(pose: Pose, twist: Callable[[float], np.ndarray], t: float, dt: float) -> Pose:
    """One fourth-order Magnus step of ``dg/dt = g ξ^(t)`` from t to t + dt:
    ``Θ = dt/2 (ξ1 + ξ2) + √3 dt²/12 [ξ1, ξ2]`` at the two Gauss points, ``g ← g exp(Θ)``.
    Costs exactly two evaluations of ``twist``."""
    x1, x2 = twist(t + _G1 * dt), twist(t + _G2 * dt)
    theta = 0.5 * dt * (x1 + x2) + (math.sqrt(3) / 12) * dt * dt * twist_bracket(x1, x2)
    dx, dq = se3_exp(theta)
    return pose.compose(dx, dq)


def rkmk_step(pose: Pose, twist: Callable[[float, Pose], np.ndarray], t: float, dt: float
              ) -> Pose:
    """One fourth-order Runge–Kutta–Munthe-Kaas step of ``dg/dt = g ξ^(t, g)`` when the twist
    depends on the pose too (a load given in the lab frame): :func:`rkmk_steps` for one
    pose; four evaluations of ``twist``."""
    return rkmk_steps([pose], lambda tau, poses: [twist(tau, poses[0])], t, dt)[0]


def rkmk_steps(poses: Sequence[Pose], twists: Callable[[float, list[Pose]], Sequence[np.ndarray]],
               t: float, dt: float) -> list[Pose]:
    """One fourth-order Runge–Kutta–Munthe-Kaas step of several bodies whose twists depend
    on all their poses together (``twists(t, poses)``: swimmers coupled through the fluid):
    the classical RK4 stages in the Lie algebra for each ``g = g₀ exp(u)``, whose
    ``u' = dexp⁻¹₋ᵤ(ξ)`` for this right-hand (body-twist) form, each stage corrected by
    ``k + [u, k]/2 + [u, [u, k]]/12`` (the same bracket sign as :func:`magnus_step`); four
    evaluations of ``twists``."""
    def corrected(u: np.ndarray, k: np.ndarray) -> np.ndarray:
        b = twist_bracket(u, k)
        return k + 0.5 * b + twist_bracket(u, b) / 12.0

    def stage(us: list[np.ndarray], tau: float) -> list[np.ndarray]:
        moved = [pose.compose(*se3_exp(u)) for pose, u in zip(poses, us, strict=True)]
        return [corrected(u, dt * xi) for u, xi in zip(us, twists(tau, moved), strict=True)]

    k1 = [dt * np.asarray(xi, float) for xi in twists(t, list(poses))]
    k2 = stage([0.5 * k for k in k1], t + 0.5 * dt)
    k3 = stage([0.5 * k for k in k2], t + 0.5 * dt)
    k4 = stage(k3, t + dt)
    return [pose.compose(*se3_exp((a + 2.0 * b + 2.0 * c + d) / 6.0))
            for pose, a, b, c, d in zip(poses, k1, k2, k3, k4, strict=True)]


def screw_mean_velocity(rotation: np.ndarray, displacement: np.ndarray, period: float,
                        tol: float = 1e-12) -> np.ndarray:
    """Long-time mean lab velocity of the motion repeating the rigid displacement
    ``g_T = (rotation, displacement)`` every ``period``, starting at the identity.

    With axis ω̂ of the rotation, positions after n periods are ``Σ_k Q^k d``: the part of d
    across ω̂ circles and stays bounded, so the mean is ``ω̂ (ω̂·d) / T`` (``d / T`` if Q = I).
    """
    w = np.array([rotation[2, 1] - rotation[1, 2], rotation[0, 2] - rotation[2, 0],
                  rotation[1, 0] - rotation[0, 1]])
    if np.linalg.norm(w) < tol and np.trace(rotation) > 0:
        return displacement / period
    if np.linalg.norm(w) > 1e-6:
        axis = w / np.linalg.norm(w)
    else:  # rotation by nearly π: the axis spans the range of (Q + I)
        sym = rotation + rotation.T + 2.0 * np.eye(3)
        axis = sym[:, int(np.argmax(np.linalg.norm(sym, axis=0)))]
        axis = axis / np.linalg.norm(axis)
    return axis * float(axis @ displacement) / period
