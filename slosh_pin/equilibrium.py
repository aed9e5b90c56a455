"""Relative equilibrium of the spinning stack: where the slosh bodies sit at rest relative to the core.

Steady spin at ``w`` rad/s is a relative equilibrium when every slosh body is at rest relative to the
core and the stack spins rigidly about a principal axis through its CM. At the neutral pose this holds
for bodies on the spin axis (the bundled models) and for pendulums pointing radially; a pendulum off the
axis and not radial is pulled round by the centrifugal field until its pivot spring balances it, and
that moves the stack's CM and tilts its principal axis.

The steady-spin conditions, for joint rotations R_j = exp(u_j) (u in each joint's local tangent, as
``pin.integrate``), with the spin axis a(u) re-derived as the principal axis of the *deflected* stack
nearest the root link's z axis (:func:`slosh_pin.spin.stack_axes` of that pose) and the CM at rest:

    r(u) = rnea(q(u), v_spin(u), 0)[joints] - tau_spring(q(u))[joints] = 0        (N m)

r is the gradient of the effective (centrifugal + spring) potential

    V_w(u) = 1/2 sum theta_j^T K_j theta_j - 1/2 w^2 a^T I_cm(u) a            (J)

(the rigid rotation's kinetic energy at fixed w acts as a potential; a^T I a is stationary in a because
a is an eigenvector, so only I_cm's dependence on u enters). :func:`relative_equilibrium` solves
r(u) = 0 by Newton's method from the neutral pose, with the Hessian dr/du from Pinocchio's RNEA and
centroidal derivatives (:meth:`_Problem.hessian`; central differences near a spherical stack). Newton
is "saddle-free" (the Hessian's eigenvalues taken in absolute value) and backtracks on V_w, so it goes
*down* the potential: to the equilibrium the damped slosh body settles into (e.g. a pendulum swung out
to point away from the spin axis), not to the unstable one pointing inward. From the neutral pose it
is a chord Newton (one Hessian serves while the steps converge fast, :data:`CHORD_CUT`), and a polish
with one fresh Hessian then takes the residual to rounding; the fall from a saddle
(:func:`escape_saddle`) takes full Newton steps.

When the neutral pose already satisfies the conditions (to :data:`EQUILIBRIUM_RTOL`), it is used as is:
the bundled models' numbers are unchanged.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .dynamics import Dynamics
from .errors import SloshModelError
from .pivot import pivot_jacobians, pivot_torque, rotation_vectors, spring_energy
from .so3 import joint_rotation
from .spin import StackAxes, initial_state, stack_axes, steady_spin_velocity
from .springs import SPRING_LAWS
from .urdf import SloshModel

#: _Problem.hessian falls back on finite differences when the spin moment is within this fraction of the
#: largest moment of a transverse one (the spin axis' derivative divides by their difference).
SPIN_GAP_RTOL = 1e-6
#: Steady spin is an equilibrium when max |dv/dt| <= EQUILIBRIUM_RTOL w^2 max(1 m, |CM|) (1/s^2, m/s^2).
EQUILIBRIUM_RTOL = 1e-9
#: Newton iterations before giving up (quadratic convergence needs < 10 near the solution).
MAX_ITERATIONS = 100
#: Largest joint rotation (rad) per Newton step: keeps the first steps of a large swing-out in the
#: region where the local quadratic model means something.
MAX_STEP = 0.5
#: Fraction of the way to its spring law's singular set a sprung joint may go (the rotation-vector
#: law's cut at |theta| = pi; the Euler law's gimbal lock at |b| = pi/2 and wrap at |a|, |c| = pi):
#: there the spring torque jumps or blows up and the model does not hold.
SPRING_MARGIN = 0.95


@dataclass(frozen=True)
class RelativeEquilibrium:
    """Steady spin at ``w`` rad/s about ``axes.spin`` (root frame, through ``axes.com``).

    q: configuration (base at the identity pose); v: its steady-spin velocity (joints at rest);
    axes: mass properties of the stack *in this pose*; deflection: (n, 3) rotation vector of each slosh
    joint (rad); residual: max |dv/dt| there (1/s^2); iterations: Newton steps taken (0: the neutral pose).
    """
    w: float
    q: np.ndarray
    v: np.ndarray
    axes: StackAxes
    deflection: np.ndarray
    residual: float
    iterations: int

    @property
    def deflected(self) -> bool:
        return self.iterations > 0

    @property
    def deflection_deg(self) -> np.ndarray:
        """Each slosh joint's rotation angle away from its neutral pose (degrees)."""
        return np.degrees(np.linalg.norm(self.deflection, axis=1)) if len(self.deflection) else np.zeros(0)

    def initial_state(self, sm: SloshModel, nutation_deg: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(q, v): this pose, spinning at w with a transverse rate giving ``nutation_deg`` of nutation
        (as :func:`slosh_pin.spin.initial_state`, which it is for the neutral pose)."""
        if not self.deflected:
            return initial_state(sm, w=self.w, nutation_deg=nutation_deg, axes=self.axes)
        _, v = initial_state(sm, w=self.w, nutation_deg=nutation_deg, axes=self.axes)  # validates nutation_deg; v uses axes
        return self.q.copy(), v


def spring_singularity(sm: SloshModel, q: np.ndarray, margin: float = SPRING_MARGIN,
                       gimbal_margin: float | None = None) -> str:
    """Which sprung slosh joint, if any, is within ``margin`` of its spring law's singular set (within
    ``gimbal_margin`` of the Euler law's gimbal lock, default ``margin``), and why that matters; ""
    when none is. Joints without stiffness have no spring to break."""
    for j in sm.slosh:
        if max(j.stiffness) > 0:
            why = SPRING_LAWS[j.spring].singular(joint_rotation(q, j.idx_q), j.name, j.stiffness, margin,
                                                 gimbal_margin)
            if why:
                return why
    return ""


def spring_cut_crossed(sm: SloshModel, q_before: np.ndarray, q_after: np.ndarray) -> str:
    """Which sprung slosh joint, if any, passed through its spring's cut between two poses (its
    rotation vector, or Euler angle a or c, flipped sign near 180 deg); "" when none did."""
    for j in sm.slosh:
        if max(j.stiffness) > 0:
            why = SPRING_LAWS[j.spring].crossed(joint_rotation(q_before, j.idx_q),
                                                joint_rotation(q_after, j.idx_q), j.name, j.stiffness)
            if why:
                return why
    return ""


def _tolerance(axes: StackAxes, *, w: float) -> float:
    return EQUILIBRIUM_RTOL * w * w * max(1.0, float(np.linalg.norm(axes.com)))


def _torque_balanced(g: np.ndarray, stiffness: float) -> bool:
    """The joints' torque imbalance g = r(u) (N m) below what EQUILIBRIUM_RTOL rad of joint angle would
    make at the effective potential's largest curvature ``stiffness`` (N m/rad, from the search's last
    Hessian): a scale of the bodies themselves, not of the stack (a 3e-4 kg pendulum's torques are far
    below any stack-sized one)."""
    return float(np.abs(g).max()) <= EQUILIBRIUM_RTOL * stiffness


def acceleration_residual(dyn: Dynamics, q: np.ndarray, v: np.ndarray) -> float:
    """Max |dv/dt| (1/s^2 or m/s^2) at a supposed steady-spin state: zero at a relative equilibrium."""
    return float(np.abs(dyn.acceleration(q, v)).max())


class _Problem:
    """The steady-spin conditions of one model at one spin rate, in the joints' tangent coordinates."""

    def __init__(self, sm: SloshModel, *, w: float):
        self.sm, self.w = sm, w
        self.model = sm.model
        self.dyn = Dynamics(sm)
        self.data = self.model.createData()
        self.axes_data = self.model.createData()  # stack_axes' own (the gradient's rnea uses self.data)
        self.nv = self.model.nv
        self.q0 = pin.neutral(self.model)

    def pose(self, q: np.ndarray, du: np.ndarray) -> np.ndarray:
        return pin.integrate(self.model, q, np.concatenate([np.zeros(6), du]))

    def state(self, q: np.ndarray) -> tuple[StackAxes, np.ndarray]:
        axes = stack_axes(self.sm, q, self.axes_data)
        return axes, steady_spin_velocity(self.sm, axes, w=self.w)

    def gradient(self, q: np.ndarray) -> np.ndarray:
        """r(u) (N m): the joints' generalised force imbalance in steady spin = dV_w/du."""
        _, v = self.state(q)
        f = pin.rnea(self.model, self.data, q, v, np.zeros(self.nv))
        tau = pivot_torque(self.dyn.pivots, q, np.zeros(self.nv), self.nv)
        return (f - tau)[6:]

    def potential(self, q: np.ndarray) -> float:
        """V_w (J): pivot springs minus the rigid spin's kinetic energy at fixed w."""
        axes = stack_axes(self.sm, q, self.axes_data)
        return spring_energy(self.dyn.pivots, q) - 0.5 * self.w**2 * axes.i_spin

    def hessian(self, q: np.ndarray) -> np.ndarray:
        """dr/du (N m/rad, symmetrised) at pose q, analytically: with v(u) the steady-spin velocity of
        the pose's own axes, r = rnea(q, v(q), 0)[joints] - tau_spring, so

            dr/du = d rnea/dq + d rnea/dv_base dv_base/du - d tau_spring/du,

        Pinocchio's RNEA derivatives for the first two factors, and dv_base/du from the CM's Jacobian
        and the spin axis' derivative as an eigenvector of I_cm (first-order perturbation: da = sum_k
        e_k e_k^T dI a / (I_s - I_k)), dI_cm/du from the centroidal momentum's derivative of a unit
        rigid rotation (h = I_cm omega); the spring's from :func:`~slosh_pin.pivot.pivot_jacobians`.
        Equal to :meth:`hessian_differences` to ~1e-9 (tests/test_validation.py) at 2-7x less cost;
        that one when the spin moment is within SPIN_GAP_RTOL of a transverse one (the derivative of
        the axis is then ill-conditioned either way)."""
        model, nv, w = self.model, self.nv, self.w
        axes, v = self.state(q)
        lam, vec, s = axes.moments, axes.axes, axes.spin_index
        others = [k for k in range(3) if k != s]  # the transverse axes
        gaps = [float(lam[s] - lam[k]) for k in others]
        if min(abs(g) for g in gaps) <= SPIN_GAP_RTOL * float(np.abs(lam).max()):
            return self.hessian_differences(q)
        zero = np.zeros(nv)
        dtau_dq, dtau_dv, _ = pin.computeRNEADerivatives(model, self.data, q, v, zero)
        a = vec[:, s]
        # (dI/du_j) a: the derivative of the centroidal angular momentum I_cm omega of the rigid rotation
        # omega = a (joints at rest; about the CM it does not depend on the base's linear velocity)
        rigid = np.zeros(nv)
        rigid[3:6] = a
        dia = pin.computeCentroidalDynamicsDerivatives(model, self.axes_data, q, rigid, zero)[0][3:, 6:]
        da = np.zeros((3, nv - 6))
        for k, gap in zip(others, gaps):
            e = vec[:, k]
            da += np.outer(e, e.dot(dia) / gap)
        jcom = pin.jacobianCenterOfMass(model, self.axes_data, q)[:, 6:]
        omega = w * a
        dv_base = np.empty((6, nv - 6))
        dv_base[3:] = w * da
        # d(C x omega) = dC x omega + C x d omega, as products with the cross-product matrices
        dv_base[:3] = _skew(axes.com).dot(dv_base[3:]) - _skew(omega).dot(jcom)
        spring = pivot_jacobians(self.dyn.pivots, q, nv)[0]
        h = dtau_dq[6:, 6:] + dtau_dv[6:, :6].dot(dv_base) - spring[6:, 6:]
        return 0.5 * (h + h.T)

    def hessian_differences(self, q: np.ndarray, eps: float = 1e-6) -> np.ndarray:
        """dr/du by central differences of :meth:`gradient` (step ``eps`` rad, symmetrised)."""
        n = self.nv - 6
        h = np.empty((n, n))
        for i in range(n):
            e = np.zeros(n)
            e[i] = eps
            h[:, i] = (self.gradient(self.pose(q, e)) - self.gradient(self.pose(q, -e))) / (2 * eps)
        return 0.5 * (h + h.T)


def _skew(x: np.ndarray) -> np.ndarray:
    """[x]_x, the matrix of x cross . (3 x 3)."""
    x0, x1, x2 = x.tolist()
    return np.array(((0.0, -x2, x1), (x2, 0.0, -x0), (-x1, x0, 0.0)))


def _body_link(sm: SloshModel, joint_id: int) -> str:
    for f in sm.model.frames:
        if f.parentJoint == joint_id and f.type == pin.FrameType.BODY:
            return f.name
    return sm.model.names[joint_id]


def _refuse(sm: SloshModel, prob: _Problem, why: str) -> SloshModelError:
    """The error naming the slosh body whose pivot is most out of balance at the neutral pose."""
    r0 = prob.gradient(prob.q0).reshape(-1, 3)
    worst = int(np.argmax(np.linalg.norm(r0, axis=1)))
    sj = sm.slosh[worst]
    return SloshModelError(
        f"{sm.source}: slosh body {_body_link(sm, sj.joint_id)!r} (joint {sj.name!r}, {sj.kind}) is not "
        f"in relative equilibrium at its neutral pose under spin at {prob.w:.6g} rad/s: unbalanced "
        f"pivot torque {np.linalg.norm(r0[worst]):.4g} N m (centrifugal against spring; a pendulum off "
        f"the spin axis must point radially, away from the axis, or have a spring that balances it); "
        f"and no equilibrium was found near it: {why}")


def _polish(prob: _Problem, dyn: Dynamics, eq: RelativeEquilibrium) -> RelativeEquilibrium:
    """Newton steps past the tolerance while they still help: quadratic convergence takes the
    residual to rounding level in one or two, so the pose does not depend on where the tolerance cut.
    One fresh Hessian at the pose the search ended on serves every step (the pose then moves by less
    than the search's tolerance)."""
    curvature = _Curvature(prob.hessian(eq.q))
    for _ in range(POLISH_STEPS):
        step = curvature.newton(prob.gradient(eq.q))
        q = prob.pose(eq.q, step)
        axes, v = prob.state(q)
        resid = acceleration_residual(dyn, q, v)
        if not resid < 0.5 * eq.residual:
            break
        eq = RelativeEquilibrium(eq.w, q, v, axes, rotation_vectors(dyn.pivots, q), resid, eq.iterations + 1)
    return eq


#: Newton steps of the polish past the tolerance at most (each one gradient, with one Hessian).
POLISH_STEPS = 4
#: The search from the neutral pose keeps its Hessian (a chord Newton) while each step cuts the largest
#: torque imbalance at least this much (a fresh finite-difference Hessian costs 2 n gradients, n = 3 x
#: slosh joints; the analytic one of _Problem.hessian since session 11 about 6 gradients' cost, so the
#: chord still pays). Measured per search on 239 random stacks, full Newton -> chord: 4.9 -> 3.1 Hessians,
#: 88 -> 59 gradients, equilibrium and linearisation 0.73x the time. An independent review (without
#: CHORD_STEP) found 7.0 -> 4.1 Hessians on 1,200 stacks far from neutral (tilted arms, weak springs,
#: Euler springs, 0.01-300 kg bobs, products of inertia), taus within 4e-6 (the largest on stacks with
#: |tau| > 1e5 s: rounding), no new refusal.
CHORD_CUT = 0.25
#: ... and only once its steps are this small (largest joint, rad): through a large swing (a pendulum
#: off the axis falling between wells) every step takes a fresh Hessian, as the full Newton search
#: always did, so the well it reaches is the one it reached (an independent review: without this
#: limit the chord changed the well on 6 of 600 tip-over stacks with pivots off the axis)
CHORD_STEP = 0.05


class _Curvature:
    """The eigen-decomposition of V_w's Hessian, kept between Newton steps (saddle-free: |lambda|)."""

    def __init__(self, h: np.ndarray):
        self.lam, self.vec = np.linalg.eigh(h)
        self.big = float(np.abs(self.lam).max()) if self.lam.size else 0.0
        self.keep = np.abs(self.lam) > 1e-10 * self.big  # drop symmetry directions (e.g. swirl with no spring)

    def newton(self, g: np.ndarray, saddle_free: bool = False) -> np.ndarray:
        vec, lam = self.vec[:, self.keep], self.lam[self.keep]
        return -vec @ ((vec.T @ g) / (np.abs(lam) if saddle_free else lam))


def relative_equilibrium(sm: SloshModel, *, w: float, axes: StackAxes | None = None,
                         dyn: Dynamics | None = None) -> RelativeEquilibrium:
    """The relative equilibrium at spin ``w`` rad/s nearest the neutral pose (see the module doc).

    axes: the neutral pose's :func:`~slosh_pin.spin.stack_axes` and dyn: a :class:`Dynamics` of ``sm``,
    if already made. Raises :class:`SloshModelError` naming the slosh body when Newton finds no
    equilibrium.
    """
    dyn = dyn or Dynamics(sm)
    q = pin.neutral(sm.model)
    axes = axes or stack_axes(sm)
    v = steady_spin_velocity(sm, axes, w=w)
    resid = acceleration_residual(dyn, q, v)
    if resid <= _tolerance(axes, w=w) or not sm.slosh:
        return RelativeEquilibrium(w, q, v, axes, np.zeros((len(sm.slosh), 3)), resid, 0)

    return _descend(sm, _Problem(sm, w=w), dyn, q)


def _descend(sm: SloshModel, prob: "_Problem", dyn: Dynamics, q: np.ndarray,
             refuse=None, chord: bool = True) -> RelativeEquilibrium:
    """Saddle-free Newton with backtracking on V_w from pose q to the relative equilibrium below it;
    refuse(why) makes the error when there is none (default: :func:`_refuse`). chord: keep the
    Hessian while full steps cut the imbalance CHORD_CUT-fold (else a fresh one every step)."""
    refuse = refuse or (lambda why: _refuse(sm, prob, why))
    w = prob.w
    energy, g = prob.potential(q), prob.gradient(q)
    refresh = True
    for it in range(1, MAX_ITERATIONS + 1):
        if refresh:
            curvature = _Curvature(prob.hessian(q))
        if not np.any(curvature.keep):
            raise refuse("the steady-spin conditions do not depend on the joint angles")
        step = curvature.newton(g, saddle_free=True)
        longest = np.linalg.norm(step.reshape(-1, 3), axis=1).max()
        if longest > MAX_STEP:
            step *= MAX_STEP / longest
        slope = float(g @ step)
        alpha = 1.0
        while True:
            trial = prob.pose(q, alpha * step)
            e_trial = prob.potential(trial)
            # (slack: near the solution V_w changes by less than its rounding, ~1e-16 |V_w|)
            if e_trial <= energy + 1e-4 * alpha * slope + 1e-13 * abs(energy) or alpha < 1e-6:
                break
            alpha *= 0.5
        q, energy = trial, e_trial
        theta = rotation_vectors(dyn.pivots, q)
        singular = spring_singularity(sm, q)
        if singular:
            raise refuse(f"the search reached a pose where the spring model does not hold: {singular}")
        axes, v = prob.state(q)
        resid = acceleration_residual(dyn, q, v)
        g_before, g = g, prob.gradient(q)  # (also the next iteration's)
        # balanced when the accelerations vanish, or the pivot torques do (a slosh body of tiny inertia
        # turns a rounding-level torque into a large acceleration: 1e-15 N m / 1e-9 kg m^2)
        if resid <= _tolerance(axes, w=w) or _torque_balanced(g, curvature.big):
            return _polish(prob, dyn, RelativeEquilibrium(w, q, v, axes, theta, resid, it))
        if alpha < 1e-6 and np.linalg.norm(alpha * step) < 1e-14:
            break
        # keep the Hessian while a full step cut the imbalance well (chord Newton); else a fresh one
        refresh = not (chord and alpha == 1.0 and longest <= CHORD_STEP
                       and np.abs(g).max() <= CHORD_CUT * np.abs(g_before).max())
    raise refuse(f"Newton stalled after {it} iterations with residual acceleration "
                            f"{resid:.3g} 1/s^2")


#: Size (rad, largest joint) of the push off an unstable equilibrium along V_w's most negative curvature.
KICK = 0.05


def escape_saddle(sm: SloshModel, eq: RelativeEquilibrium,
                  dyn: Dynamics | None = None) -> list[RelativeEquilibrium]:
    """The relative equilibria the damped slosh bodies fall into from ``eq`` when ``eq`` is a maximum
    or saddle of V_w: Newton down from ``eq`` pushed :data:`KICK` either way along the most negative
    curvature; the lower pose, or both when they are equally low (mirror images, e.g. a second pendulum
    off the axis; the spin sense can still tell their time constants apart). Empty when V_w curves upward
    in every direction at ``eq`` (nothing to fall into: an instability there is not a static one).

    The case: a pendulum on the spin axis whose spring is weaker than the centrifugal pull of its own
    tilt (Triana: k < 9.88 N m/rad at 60 rpm, 61.7 at 150 rpm; the critical k grows as w^2). Its neutral
    pose satisfies the steady-spin conditions but tips over, to a ring of off-axis poses (any direction
    about the axis, by symmetry: the push picks one).

    Whether ``eq`` tips is decided by the dynamics, not by V_w alone: :func:`slosh_pin.linear.linearize`
    calls this only when a slosh mode of its linearisation grows (gyroscopic coupling can hold a body on
    a maximum of V_w; with damping it rarely does for long). Raises SloshModelError, naming the body, when
    the descent finds no pose where the model holds.
    """
    dyn, w = dyn or Dynamics(sm), eq.w
    prob = _Problem(sm, w=w)
    where = ("its steady-spin pose" if not eq.deflected else
             "its deflected pose (slosh joints turned " + ", ".join(f"{d:.3g}" for d in eq.deflection_deg)
             + " deg)")
    lam, vec = np.linalg.eigh(prob.hessian(eq.q))
    if not lam.size or not lam.min() < -1e-9 * np.abs(lam).max():
        return []
    kick = vec[:, int(np.argmin(lam))]
    per_joint = np.linalg.norm(kick.reshape(-1, 3), axis=1)
    kick = KICK * kick / per_joint.max()
    sj = sm.slosh[int(np.argmax(per_joint))]

    def refuse(why: str) -> SloshModelError:
        return SloshModelError(
            f"{sm.source}: slosh body {_body_link(sm, sj.joint_id)!r} (joint {sj.name!r}) tips over from "
            f"{where} at {w:.6g} rad/s (its pivot spring is weaker than the centrifugal pull of its own "
            f"tilt: the effective potential curves down there, {lam.min():.4g} N m/rad), and no stable "
            f"equilibrium was found off it: {why}")
    # full Newton here: a fall from a saddle may have several wells, and which one a descent reaches
    # depends on its path (an independent review: the chord changed the well on 126 of 560 on-axis
    # tip-over stacks of 2-3 pendulums); the full steps keep the path this search always took
    found = [_descend(sm, prob, dyn, prob.pose(eq.q, sign * kick), refuse, chord=False) for sign in (1.0, -1.0)]
    energy = [prob.potential(f.q) for f in found]
    low = min(energy)
    keep = [f for f, e in zip(found, energy) if e <= low + 1e-9 * abs(low)]
    if len(keep) == 2 and np.abs(pin.difference(sm.model, keep[0].q, keep[1].q)).max() < 1e-6:
        keep = keep[:1]  # the same pose from both sides
    return keep


def potential_curvature(sm: SloshModel, *, w: float, q: np.ndarray | None = None) -> np.ndarray:
    """Eigenvalues (ascending, N m/rad) of the Hessian of the effective potential V_w (module doc) in
    the slosh joints' tangent coordinates at pose ``q`` (default: the neutral pose), spin ``w`` rad/s.
    A negative one: the pose is a maximum or saddle of V_w and tips over under damping."""
    prob = _Problem(sm, w=w)
    if q is None:
        q = prob.q0
    else:  # V_w depends on the joints alone: the base at the identity pose, as the search keeps it
        q = np.array(q, float)
        q[:7] = prob.q0[:7]
    return np.linalg.eigvalsh(prob.hessian(q))
