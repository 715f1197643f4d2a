"""Free swimming: body-frame velocities over a period, the lab frame, the mean velocity and the
hydrodynamic efficiency (docs/model.md §4), and the fixed-cost stepper used in real time.

For c = 0 the body-frame problem is 2π-periodic: U, Ω and the power are sampled at a few times,
interpolated by trigonometric polynomials, and the lab motion over one period (a rigid screw
``g_T``) is integrated with fourth-order Magnus steps. The mean lab velocity is the exact
long-time limit of the repeated screw (:func:`screw_mean_velocity`).

For c ≠ 0 the shape is exactly the c = 0 shape rotated about z by ``θ = -Kct``, so
``U_c = R_z(-Kct) U_0``, ``Ω_c = R_z(-Kct) Ω_0 + Kc ẑ`` and the lab motion is that of c = 0:
the default path solves c = 0 and rotates. :func:`integrate` is the general integrator that
solves the c ≠ 0 problem directly at every stage (used to verify that reduction).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .accuracy import Accuracy
from .filament import FilamentSolver, Solution
from .gait import Gait
from .kinematics import Pose, magnus_step, rkmk_step, rotation_z, screw_mean_velocity
from .loads import MAX_LOAD_TWIST, MAX_TURN, Load, LoadError
from .resolution import Resolution

__all__ = [
    "TrigInterpolant",
    "BodySignals",
    "SwimResult",
    "PeriodMeans",
    "period_means",
    "signals_of",
    "integrate",
    "body_twist",
    "SwimmerState",
    "Swimmer",
    "PERIOD",
]

PERIOD = 2.0 * math.pi
#: Magnus steps per period for the lab-frame integration of the interpolated signals.
LAB_STEPS = 256


class TrigInterpolant:
    """Trigonometric interpolant of 2π-periodic samples taken at ``t_k = 2πk/n``.

    ``g(t) = Σ_k (a_k cos kt + b_k sin kt)``, exact at the samples; for even n the Nyquist term
    is ``a_{n/2} cos(nt/2)``. Evaluation costs O(n) whatever t.
    """

    def __init__(self, samples: np.ndarray) -> None:
        samples = np.asarray(samples, float)
        n = samples.shape[0]
        coef = np.fft.rfft(samples, axis=0) / n
        k = np.arange(coef.shape[0])
        scale = np.where((k == 0) | ((n % 2 == 0) & (k == n // 2)), 1.0, 2.0)
        self.k = k.astype(float)
        self.a = (scale[:, None] * coef.real.reshape(len(k), -1))
        self.b = (-scale[:, None] * coef.imag.reshape(len(k), -1))
        self.shape = samples.shape[1:]

    def __call__(self, t: float) -> np.ndarray:
        kt = self.k * t
        return (np.cos(kt) @ self.a + np.sin(kt) @ self.b).reshape(self.shape)

    @property
    def mean(self) -> np.ndarray:
        """Period mean (the k = 0 coefficient)."""
        return self.a[0].reshape(self.shape)


@dataclass(frozen=True)
class BodySignals:
    """c = 0 body-frame samples over one period: times, U, Ω, power, length, the force
    density ``f`` (samples, Q, 3) on the solver's nodes (fixed parameter values s') and the
    swimmer's 6×6 resistance (samples, 6, 6), for loads."""

    t: np.ndarray
    U: np.ndarray
    Omega: np.ndarray
    power: np.ndarray
    L: np.ndarray
    f: np.ndarray
    resistance: np.ndarray | None = None

    @property
    def twist(self) -> TrigInterpolant:
        """Interpolant of the body twist ``ξ = (U, Ω)``."""
        return TrigInterpolant(np.concatenate([self.U, self.Omega], axis=1))


def signals_of(sols: list[Solution]) -> BodySignals:
    """The signals of solutions at the equispaced times ``t_k = 2πk/n`` (in that order)."""
    resist = None if any(s.resistance is None for s in sols) else \
        np.array([s.resistance for s in sols])
    return BodySignals(np.array([s.t for s in sols]), np.array([s.U for s in sols]),
                       np.array([s.Omega for s in sols]), np.array([s.power for s in sols]),
                       np.array([s.L for s in sols]), np.array([s.f for s in sols]), resist)


def period_screw(twist: Callable[[float], np.ndarray], steps: int = LAB_STEPS) -> Pose:
    """Lab pose after one period from the identity (the rigid screw ``g_T``)."""
    pose = Pose.identity()
    dt = PERIOD / steps
    for i in range(steps):
        pose = magnus_step(pose, twist, i * dt, dt)
    return pose


@dataclass(frozen=True)
class PeriodMeans:
    """Period averages of sampled signals: ``U_mean`` the long-time mean lab velocity,
    ``U_tilde = |U_mean|``, ``power`` ⟨P⟩, ``eta = ξ∥ L Ũ² / ⟨P⟩`` and the period screw."""

    U_mean: np.ndarray
    U_tilde: float
    power: float
    eta: float
    screw: Pose


def period_means(signals: BodySignals, xi_par: float, length0: float) -> PeriodMeans:
    """Integrate the lab screw ``g_T`` of the interpolated twist with Magnus steps, take its
    exact long-time mean velocity and ``η = ξ∥ L Ũ² / ⟨P⟩`` (docs/model.md §4). A gait that
    does no work (a rigidly rotating regular helix) does not swim: η = 0."""
    screw = period_screw(signals.twist)
    U_mean = screw_mean_velocity(screw.rotation, screw.x, PERIOD)
    U_tilde = float(np.linalg.norm(U_mean))
    P = float(np.mean(signals.power))
    eta = xi_par * length0 * U_tilde**2 / P if P > 0 else 0.0
    return PeriodMeans(U_mean, U_tilde, P, eta, screw)


@dataclass(frozen=True)
class SwimResult:
    """Averages of one gait (docs/model.md §4): ``U_mean`` long-time mean lab velocity,
    ``U_tilde = |U_mean|``, ``Uz_mean`` its z component (lab), ``Ub_mean`` body-frame mean of U,
    ``eta`` efficiency ``ξ∥ L Ũ² / ⟨P⟩`` (a fraction), with the run's L, ε, c0, resolution
    and its :class:`~.accuracy.Accuracy`; ``solver`` is the c = 0 solver whose nodes the
    sampled force densities live on."""

    gait: Gait
    model: str
    U_mean: np.ndarray
    U_tilde: float
    Uz_mean: float
    Ub_mean: np.ndarray
    eta: float
    power_mean: float
    L: float
    eps: float
    c0: float
    resolution: Resolution
    signals: BodySignals
    screw: Pose
    accuracy: Accuracy | None = None
    wall_time: float = field(default=0.0)
    solver: FilamentSolver | None = field(default=None, repr=False, compare=False)

    @property
    def direction(self) -> str:
        """'with' the wave (⟨U_z⟩ > 0, waves travel towards +z) or 'against' it."""
        return "with" if self.Uz_mean > 0 else "against"


def body_mean_velocity(gait: Gait, signals: BodySignals) -> np.ndarray:
    """Long-time mean of the body-frame U for the gait's c: for c = 0 the period mean; for
    c ≠ 0, ``U_c = R_z(-Kct) U_0(t)`` keeps only the z mean unless Kc is an integer k, when the
    k-th harmonic of U_0 adds a constant in-plane part."""
    interp = TrigInterpolant(signals.U)
    mean = interp.mean.copy()
    kc = gait.K * gait.c
    if kc == 0.0:
        return mean
    k = round(kc)
    mean[:2] = 0.0
    if abs(kc - k) < 1e-12 and 0 < abs(k) < len(interp.k):
        # time mean of R_z(-kt) (a cos kt + b sin kt) over a period
        a, b = interp.a[abs(k), :2], interp.b[abs(k), :2] * np.sign(k)
        mean[0] = 0.5 * (a[0] + b[1]) if k > 0 else 0.5 * (a[0] - b[1])
        mean[1] = 0.5 * (a[1] - b[0]) if k > 0 else 0.5 * (a[1] + b[0])
    return mean


def integrate(solver: FilamentSolver, t_end: float, steps: int,
              pose: Pose | None = None, load: Load | None = None
              ) -> tuple[np.ndarray, list[Pose], np.ndarray]:
    """General time integrator: a direct solve at every stage (any c; the body frame need
    not be periodic): Magnus steps (two stages), or with a pose-dependent ``load`` (inside the
    force balance of every solve) Runge–Kutta–Munthe-Kaas steps (four stages). The poses are
    the body frame's. A solver of a gait (:func:`~.solvers.make_solver`) solves in its c = 0
    frame, turned from the body's by ``R_z(-Kct)`` (its ``frame_spin`` Kc): the load goes into
    that frame by :func:`c0_wrench` and the twist comes back by :func:`body_twist`, as in the
    swimmer's stepper; a solver of a c ≠ 0 centreline (``frame_spin`` 0) solves in the body
    frame directly. Returns times, poses and the body twists at the stage points."""
    pose = Pose.identity() if pose is None else pose
    dt = t_end / steps
    twists: list[np.ndarray] = []
    centre = solver.head_centre
    kc = solver.frame_spin

    def twist(t: float, at: Pose | None = None) -> np.ndarray:
        wrench = None
        if load is not None and load.active:
            wrench = c0_wrench(load.body_wrench(t, (pose if at is None else at).rotation,
                                                centre), kc, t)
        sol = solver.solve(t, load=wrench)
        xi = body_twist(np.concatenate([sol.U, sol.Omega]), kc, t)
        twists.append(xi)
        return xi

    times, poses = [0.0], [pose]
    for i in range(steps):
        if load is not None and load.pose_dependent:
            pose = rkmk_step(pose, twist, i * dt, dt)
        else:
            pose = magnus_step(pose, twist, i * dt, dt)
        times.append((i + 1) * dt)
        poses.append(pose)
    return np.array(times), poses, np.array(twists)


def body_twist(xi0: np.ndarray, kc: float, t: float) -> np.ndarray:
    """The body twist from the twist ``xi0`` in the frame co-rotating with the major wave
    (the c = 0 frame, docs/model.md §2): ``(R_z(-Kct) U₀, R_z(-Kct) Ω₀ + Kc ẑ)``."""
    if kc == 0.0:
        return xi0
    rot = rotation_z(-kc * t)
    return np.concatenate([rot @ xi0[:3], rot @ xi0[3:] + np.array([0.0, 0.0, kc])])


def c0_wrench(wrench: np.ndarray, kc: float, t: float) -> np.ndarray:
    """A force and torque (about the body origin) from body components into the frame
    co-rotating with the major wave (the c = 0 frame of :func:`body_twist`): ``R_z(Kct)``
    on each."""
    if kc == 0.0:
        return wrench
    back = rotation_z(kc * t)
    return np.concatenate([back @ wrench[:3], back @ wrench[3:]])


@dataclass(frozen=True)
class SwimmerState:
    """Real-time state: simulation time (dimensionless) and the lab pose of the body frame."""

    t: float
    pose: Pose


class Swimmer:
    """Fixed-cost stepper of a gait from its precomputed c = 0 period.

    ``twist(t)`` is ``(R_z(-Kct) U_0(t), R_z(-Kct) Ω_0(t) + Kc ẑ)`` from the interpolated
    samples; :meth:`step` is one Magnus step (two interpolant evaluations, no solve). Under a
    :class:`~.loads.Load` the twist adds the mobility times the load, ``R(t)⁻¹ E``, with the
    mobility interpolated from the inverted resistance samples (a 6×6 product per
    evaluation), and a pose-dependent load steps with Runge–Kutta–Munthe-Kaas (four
    evaluations).
    """

    def __init__(self, gait: Gait, signals: BodySignals,
                 head_centre: np.ndarray | None = None) -> None:
        self.gait = gait
        self._twist0 = signals.twist
        self._kc = gait.K * gait.c
        self.head_centre = head_centre
        self._resist = None
        self._with_mobility = self._no_mobility
        #: the largest spectral norm of the mobility at the samples: a load E adds a twist
        #: of at most about ``drift_bound × |E|`` (inf without resistance samples)
        self.drift_bound = math.inf
        #: the same for the rotation rate alone (rows Ω of the mobility): what steps resolve
        self.turn_bound = math.inf
        if signals.resistance is not None:
            n = len(signals.t)
            mobility = np.linalg.inv(signals.resistance)
            self._resist = TrigInterpolant(signals.resistance.reshape(n, 36))
            twist = np.concatenate([signals.U, signals.Omega], axis=1)
            self._with_mobility = TrigInterpolant(
                np.concatenate([twist, mobility.reshape(n, 36)], axis=1))
            self.drift_bound = float(np.linalg.norm(mobility, 2, axis=(1, 2)).max())
            self.turn_bound = float(np.linalg.norm(mobility[:, 3:], 2, axis=(1, 2)).max())

    def load_turn_rate(self, load: Load) -> float:
        """Upper bound of the rotation rate ``load`` adds, ``turn_bound × |E|``, plus the
        field's angular frequency: what the step size must resolve."""
        return self.turn_bound * load.magnitude(self.head_centre) + abs(load.field_rate)

    def check_load(self, load: Load) -> None:
        """LoadError naming the load's twist when it exceeds :data:`~.loads.MAX_LOAD_TWIST`."""
        twist = self.drift_bound * load.magnitude(self.head_centre)
        if not twist <= MAX_LOAD_TWIST:
            allowed = MAX_LOAD_TWIST / self.drift_bound
            raise LoadError(
                f"the load |E| = {load.magnitude(self.head_centre):.3g} would drive this "
                f"swimmer at up to {twist:.3g} (c_m, or rad per time unit): allowed <= "
                f"{MAX_LOAD_TWIST:g}, a load of at most {allowed:.3g} (model units, mu = 1)")

    def load_steps(self, load: Load | None, span: float) -> int:
        """Steps a span of model time needs under ``load`` for at most
        :data:`~.loads.MAX_TURN` rad of load-driven rotation per step (0 without a load)."""
        if load is None or not load.active:
            return 0
        return math.ceil(span * self.load_turn_rate(load) / MAX_TURN)

    def twist(self, t: float, load: Load | None = None, rotation: np.ndarray | None = None
              ) -> np.ndarray:
        """Body twist (U, Ω) of the gait at time t; under ``load`` with the body frame's lab
        orientation ``rotation`` (identity if None), plus the mobility times the load."""
        if load is not None and load.active:
            both = self._with_mobility(t)  # one evaluation for the twist and the mobility
            xi = both[:6] + self._drift0(t, load, np.eye(3) if rotation is None else rotation,
                                         both[6:].reshape(6, 6))
        else:
            xi = self._twist0(t)
        return body_twist(xi, self._kc, t)

    @staticmethod
    def _no_mobility(t: float) -> np.ndarray:
        raise ValueError("these signals carry no resistance samples")

    def resistance(self, t: float) -> np.ndarray:
        """The swimmer's 6×6 resistance at t in the c = 0 frame (interpolated samples)."""
        if self._resist is None:
            raise ValueError("these signals carry no resistance samples")
        return self._resist(t).reshape(6, 6)

    def _drift0(self, t: float, load: Load, rotation: np.ndarray, mobility: np.ndarray
                ) -> np.ndarray:
        """``R_0(t)⁻¹ E_0``: the load's twist in the c = 0 frame (E rotated into it)."""
        return mobility @ c0_wrench(load.body_wrench(t, rotation, self.head_centre),
                                    self._kc, t)

    def shape_rotation(self, t: float) -> np.ndarray:
        """``R_z(-Kct)``: the body-frame shape at t is the c = 0 shape rotated by this."""
        return rotation_z(-self._kc * t)

    def step(self, state: SwimmerState, dt: float, load: Load | None = None) -> SwimmerState:
        """Advance by dt: one fourth-order Magnus step, or under a pose-dependent load one
        Runge–Kutta–Munthe-Kaas step."""
        if load is not None and load.active:
            if load.pose_dependent:
                pose = rkmk_step(state.pose, lambda t, p: self.twist(t, load, p.rotation),
                                 state.t, dt)
            else:
                pose = magnus_step(state.pose, lambda t: self.twist(t, load), state.t, dt)
            return SwimmerState(state.t + dt, pose)
        return SwimmerState(state.t + dt, magnus_step(state.pose, self.twist, state.t, dt))

    def trajectory(self, times: np.ndarray, start: Pose | None = None,
                   load: Load | None = None) -> list[SwimmerState]:
        """States at increasing ``times`` (one step between consecutive times), from
        ``start`` (default the identity) at ``times[0]``."""
        state = SwimmerState(float(times[0]), Pose.identity() if start is None else start)
        states = [state]
        for t in times[1:]:
            state = self.step(state, float(t) - state.t, load)
            states.append(state)
        return states
