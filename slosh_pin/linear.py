"""Linearisation about steady spin with Pinocchio's analytic ABA derivatives.

Steady spin (slosh bodies at rest at their neutral pose, or at the relative equilibrium
:mod:`slosh_pin.equilibrium` finds when the spin pulls them out of it; rigid spin about the stack's
principal axis through the CM) is an equilibrium of the reduced state

    x = (v, u_1, ..., u_n)      v: free-flyer twist (root frame) and joint rates; u_j: joint tangent

because with zero gravity the accelerations do not depend on the base pose (its columns of
d(ddq)/dq vanish; checked in the tests). Then

    A = [[ dA/dv + Minv dtau/dv ,  (dA/dq + Minv dtau/dq)[:, joints] ],
         [ S (joint rows of the identity) ,  0                         ]]

with dA/dq, dA/dv, Minv from ``pin.computeABADerivatives`` (tangent-space, consistent with
``pin.integrate``) and dtau from :func:`slosh_pin.pivot.pivot_jacobians`.

The nutation mode is the eigenpair whose velocity part lies most in the subspace of rigid transverse
rotations about the CM (kinetic-energy metric), not simply the largest real part: with strong slosh
modes a slosh eigenvalue can be the least stable one. tau = 1 / Re(lambda) (negative: decaying) and the
frequency is |Im(lambda)|, the body-frame nutation frequency (rad/s).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .dynamics import Dynamics
from .equilibrium import RelativeEquilibrium, escape_saddle, relative_equilibrium
from .errors import SloshModelError
from .pivot import pivot_jacobians, pivot_torque
from .so3 import cross3
from .spin import StackAxes, check_nutation_exists, check_stable_spin
from .units import rad_s_to_rpm
from .urdf import ROOT_ANGULAR, ROOT_LINEAR, SloshModel


@dataclass(frozen=True)
class LinearResult:
    """Linearisation about steady spin at ``w`` rad/s.

    a: state matrix of x = (v, joint tangents); eigenvalues (1/s); mode: index of the nutation mode;
    tau_s: 1/Re(lambda) (s, negative = decaying); frequency_rad_s: |Im(lambda)| (body frame);
    participation: fraction (0..1) of the mode's kinetic energy (outside the stack's rigid translations
    and axial rotation) in rigid transverse rotation;
    equilibrium: the relative equilibrium linearised about (its ``deflected``, ``deflection_deg``, ``axes``);
    eigenvalue_error: each eigenvalue's rounding error bound (1/s), EIG_SAFETY eps |A|_F kappa_k with
    kappa_k = 1 / |y_k^H x_k| its condition number (unit left and right eigenvectors).
    """
    w: float
    a: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    mode: int
    tau_s: float
    frequency_rad_s: float
    participation: float
    rigid_frequency_rad_s: float
    equilibrium: RelativeEquilibrium | None = None
    eigenvalue_error: np.ndarray | None = None

    @property
    def nutation_eigenvalue(self) -> complex:
        return complex(self.eigenvalues[self.mode])

    @property
    def tau_err_s(self) -> float:
        """tau's rounding error bound (s): the nutation eigenvalue's (eigenvalue_error) carried to
        tau = 1 / Re(lambda), err / Re(lambda)^2; NaN without eigenvalue errors."""
        if self.eigenvalue_error is None:
            return math.nan
        rate = 1.0 / self.tau_s if self.tau_s else math.inf
        return float(self.eigenvalue_error[self.mode] / rate ** 2) if rate else math.inf

    @functools.cached_property  # (asked three times per time constant; the result is fixed with the matrix)
    def unstable_modes(self) -> np.ndarray:
        """Indices of the growing modes other than the nutation (and its conjugate) and the zero modes
        of symmetry directions (|lambda| <= ZERO_RTOL w): Re(lambda) > min(UNSTABLE_RTOL w,
        NUTATION_RTOL |Re lambda_nut|) + the eigenvalue's own rounding error bound. Empty when steady
        spin is stable but for the nutation."""
        lam = self.eigenvalues
        nut = lam[self.mode]
        other = (np.abs(lam - nut) > 0) & (np.abs(lam - np.conj(nut)) > 0) & (np.abs(lam) > ZERO_RTOL * self.w)
        err = self.eigenvalue_error if self.eigenvalue_error is not None else 0.0
        tol = min(UNSTABLE_RTOL * self.w, NUTATION_RTOL * abs(nut.real)) + err
        return np.flatnonzero(other & (lam.real > tol))

    @property
    def fastest_rate(self) -> float:
        """Largest |lambda| (1/s): sets the integrator's step."""
        return float(np.abs(self.eigenvalues).max())

    @functools.cached_property
    def slowest_decay(self) -> float:
        """Smallest decay rate -Re(lambda) (1/s) of the damped modes other than the nutation (inf when
        there is none): how long a start-up transient can last. Modes with Re(lambda) within rounding of
        0 carry no dissipation (symmetry directions, the CM's drift) and are left out."""
        lam = self.eigenvalues
        nut = lam[self.mode]
        err = self.eigenvalue_error if self.eigenvalue_error is not None else 0.0
        damped = ((np.abs(lam - nut) > 0) & (np.abs(lam - np.conj(nut)) > 0)
                  & (lam.real < -(err + DECAY_FLOOR * self.w)))
        return float(np.min(-lam[damped].real)) if damped.any() else math.inf


#: A mode decays (LinearResult.slowest_decay) when -Re(lambda) exceeds its rounding bound plus this
#: fraction of w.
DECAY_FLOOR = 1e-12
#: A mode other than the nutation grows when Re(lambda) > min(UNSTABLE_RTOL w, NUTATION_RTOL |Re
#: lambda_nut|) + its rounding error bound (1/s). Relative to the spin and to the nutation's own growth
#: (a lightly damped pendulum tips slowly, but still 25x faster than its very slow nutation grows: it must
#: not pass as stable). The rounding bound is each eigenvalue's own, EIG_SAFETY eps |A|_F kappa_k, not a
#: fraction of the fastest mode: a stiff swirl mode (near-zero spin inertia, |lambda|max = c / I up to
#: 5e12 1/s) must not hide a well-conditioned tipping mode of 0.6 1/s, while a defective zero mode
#: (kappa huge) never counts. Modes with |lambda| <= ZERO_RTOL w are the zero modes of symmetry directions
#: (a free swirl, the ring of off-axis poses) and do not count either.
UNSTABLE_RTOL = 1e-6
NUTATION_RTOL = 1e-2
EIG_SAFETY = 100.0
ZERO_RTOL = 1e-6


def state_matrix(sm: SloshModel, q: np.ndarray, v: np.ndarray, dyn: Dynamics | None = None) -> np.ndarray:
    """A = d(x_dot)/dx at (q, v), x = (v, slosh-joint tangents)."""
    dyn = dyn or Dynamics(sm)
    model, data, pv = dyn.model, dyn.data, dyn.pivots
    nv = model.nv
    tau = pivot_torque(pv, q, v, nv)
    ddq_dq, ddq_dv, minv = pin.computeABADerivatives(model, data, q, v, tau)
    dtau_dq, dtau_dv = pivot_jacobians(pv, q, nv)
    joint_cols = np.arange(6, nv)
    nj = len(joint_cols)
    a = np.zeros((nv + nj, nv + nj))
    with np.errstate(all="ignore"):  # overflowing mass properties: linearize refuses the non-finite A
        a[:nv, :nv] = ddq_dv + minv @ dtau_dv
        a[:nv, nv:] = (ddq_dq + minv @ dtau_dq)[:, joint_cols]
    # du/dt = Jr(u)^-1 v_j: identity to first order at the neutral pose (u = 0)
    a[nv:, joint_cols] = np.eye(nj)
    return a


def settle(sm: SloshModel, eq: RelativeEquilibrium, dyn: Dynamics) -> tuple[LinearResult, SloshModelError | None]:
    """Linearise about ``eq``; when a mode other than the nutation grows there and ``eq`` is a maximum
    or saddle of the effective potential (a slosh body whose spring is weaker than the centrifugal pull
    of its own tilt), about the equilibrium it falls into instead
    (:func:`~slosh_pin.equilibrium.escape_saddle`: off-axis, deflected), falling again from there while
    a slosh mode still grows and V_w still curves down (ESCAPE_ROUNDS falls at most). Returns that
    linearisation and, when the stack tips to nowhere the model holds, the error saying so (else
    None)."""
    lin = linearize_at(sm, eq, dyn)
    escape_error = None
    for _ in range(ESCAPE_ROUNDS):
        if not lin.unstable_modes.size:
            break
        try:
            fallen = escape_saddle(sm, lin.equilibrium, dyn)
        except SloshModelError as e:  # it tips, to nowhere the model holds: no time constant
            escape_error, fallen = e, []
        if not fallen:
            break
        # of the equally low poses (mirror images the spin sense tells apart), the worst case
        lin = max((linearize_at(sm, f, dyn) for f in fallen), key=lambda r: r.nutation_eigenvalue.real)
    return lin, escape_error


#: A fall from a saddle of V_w can end on another saddle (Newton stops where the gradient vanishes:
#: with several pendulums tipping, partly tipped, one may still tip along a second direction); the fall
#: is repeated from there, at most this many times in all, while a slosh mode still grows and V_w still
#: curves down somewhere (an independent review's 600 tip-over stacks: none needed more than two).
ESCAPE_ROUNDS = 4


def refuse_unstable_spin(sm: SloshModel, lin: LinearResult, escape_error: SloshModelError | None) -> None:
    """SloshModelError when a mode other than the nutation still grows after :func:`settle`: then
    there is no nutation time constant."""
    if escape_error is not None:
        raise escape_error
    if lin.unstable_modes.size:
        raise _unstable_error(sm, lin)


def linearize(sm: SloshModel, *, w: float, axes: StackAxes | None = None,
              refuse_unstable: bool = True) -> LinearResult:
    """Linearise about steady spin at ``w`` rad/s (keyword-only: ``slosh_pin.linearize(sm, rpm)`` is the
    rpm form) and pick out the nutation mode. :class:`slosh_pin.steady.SteadySpin` does the same once
    per model and spin rate and keeps it, for callers that need more than the answer.

    Steady spin must be a relative equilibrium: the neutral pose when it is one, else the pose Newton
    finds on the steady-spin conditions (:mod:`slosh_pin.equilibrium`; SloshModelError naming the body
    when there is none); a stack that tips over from it is linearised where it falls (:func:`settle`).
    If a mode other than the nutation still grows, there is no nutation time constant:
    SloshModelError, unless ``refuse_unstable`` is False (then see :attr:`LinearResult.unstable_modes`).
    """
    dyn = Dynamics(sm)
    lin, escape_error = settle(sm, relative_equilibrium(sm, w=w, axes=axes, dyn=dyn), dyn)
    if refuse_unstable:
        refuse_unstable_spin(sm, lin, escape_error)
    return lin


def _unstable_error(sm: SloshModel, lin: LinearResult) -> SloshModelError:
    """The error for steady spin that a slosh mode, not the nutation, makes unstable."""
    k = lin.unstable_modes[int(np.argmax(lin.eigenvalues[lin.unstable_modes].real))]
    lam = complex(lin.eigenvalues[k])
    nv = sm.model.nv
    joints = np.linalg.norm(np.abs(lin.eigenvectors[nv:, k]).reshape(-1, 3), axis=1)
    name = sm.slosh[int(np.argmax(joints))].name if joints.size else "?"
    eq = lin.equilibrium
    where = "steady spin" + (f" about the deflected equilibrium (slosh joints turned up to "
                             f"{eq.deflection_deg.max():.3g} deg)" if eq is not None and eq.deflected else "")
    return SloshModelError(
        f"{sm.source}: {where} at {lin.w:.6g} rad/s ({rad_s_to_rpm(lin.w):.4g} rpm) is unstable in a "
        f"slosh mode, not only in the nutation: eigenvalue {lam.real:.4g}{lam.imag:+.4g}j 1/s (grows by e "
        f"every {1 / lam.real:.3g} s), mostly joint {name!r}; the slosh bodies do not stay in relative "
        f"equilibrium, so there is no nutation time constant (stiffen that pivot or spin slower)")


def condition_numbers(vec: np.ndarray) -> np.ndarray:
    """Each eigenvalue's condition number kappa_k = 1 / |y_k^H x_k| (unit left and right eigenvectors),
    from the unit right eigenvectors (columns of ``vec``): the left ones are the rows of vec^-1, scaled,
    so kappa_k = |row k of vec^-1| |x_k|; inf for all when vec is singular (a defective matrix)."""
    try:
        inv = np.linalg.inv(vec)
    except np.linalg.LinAlgError:
        return np.full(vec.shape[1], np.inf)
    return np.linalg.norm(inv, axis=1) * np.linalg.norm(vec, axis=0)


def linearize_at(sm: SloshModel, eq: RelativeEquilibrium, dyn: Dynamics) -> LinearResult:
    """Linearise about the relative equilibrium ``eq`` and pick out the nutation mode (SloshModelError
    for spin about the intermediate axis, or a stack without nutation: :mod:`slosh_pin.spin`)."""
    w, axes, q, v = eq.w, eq.axes, eq.q, eq.v
    check_stable_spin(sm, axes)
    check_nutation_exists(sm, axes)
    return linear_result(sm, eq, state_matrix(sm, q, v, dyn), dyn)


#: Modes whose rigid-rotation share is within this fraction of the best are told apart by their
#: frequency (the nutation's is nearest the rigid stack's w |Is - It| / It).
NEAR_BEST = 0.9


@functools.lru_cache(maxsize=16)
def _upper(n: int) -> np.ndarray:
    """The (read-only) mask of an n x n matrix's upper triangle, diagonal included."""
    mask = np.triu(np.ones((n, n), dtype=bool))
    mask.flags.writeable = False
    return mask


def linear_result(sm: SloshModel, eq: RelativeEquilibrium, a: np.ndarray, dyn: Dynamics) -> LinearResult:
    """The nutation mode of the state matrix ``a`` about ``eq`` (the eigen-analysis of
    :func:`linearize_at`; studies call it directly on matrices they assemble themselves)."""
    w, axes, q = eq.w, eq.axes, eq.q
    model = sm.model
    if not np.all(np.isfinite(a)):  # e.g. masses or inertias so extreme that the derivatives overflow
        raise SloshModelError(
            f"{sm.source}: the linearisation at {w:.6g} rad/s is not finite (mass properties, stiffness "
            "or damping out of any physical range overflow the dynamics)")
    lam, vec = np.linalg.eig(a)  # LAPACK geev (numpy's: importing scipy.linalg costs ~0.4 s of start-up)
    with np.errstate(over="ignore", invalid="ignore"):  # a defective mode: kappa = inf, never "growing"
        eig_error = EIG_SAFETY * np.finfo(float).eps * np.linalg.norm(a) * condition_numbers(vec)

    # Rigid rotations about the CM about each principal axis, as generalised velocities (joints at rest).
    nv = model.nv
    m = pin.crba(model, dyn.data, q)
    # the upper triangle (crba's) mirrored: np.triu(m) + np.triu(m, 1).T, whose + 0.0 also turns a -0.0
    # into 0.0, in one select (np.triu builds its mask on every call: 15 us each)
    m = np.where(_upper(nv), m, m.T) + 0.0
    rotations = np.zeros((nv, 3))
    for i in range(3):
        rotations[ROOT_LINEAR, i] = cross3(axes.com, axes.axes[:, i])
        rotations[ROOT_ANGULAR, i] = axes.axes[:, i]
    b = rotations[:, [i for i in range(3) if i != axes.spin_index]]  # the transverse ones
    # every mode at once: kinetic energy of its velocity part and the part of it in rigid transverse
    # rotation (M-orthogonal projection onto span(b)); only oscillatory modes (Im > 0) compete
    dv = vec[:nv]
    mdv = m @ dv
    # less the mode's content in the stack's rigid neutral motions (M-orthogonal projection onto the
    # three translations and the axial rotation about the CM): near a symmetric core (nutation
    # frequency -> 0) LAPACK's nutation eigenvector came back mixed with the zero-frequency axial drift
    # and spin-rate modes, whose energy then hid its rigid transverse share (an independent review:
    # Is = 985 against 1000 kg m^2 picked a pendulum mode, tau -15.8 s against the true 2.15e6 s)
    neutral = np.zeros((nv, 4))
    neutral[ROOT_LINEAR, :3] = np.eye(3)
    neutral[:, 3] = rotations[:, axes.spin_index]
    total = np.real(np.einsum("ij,ij->j", np.conj(dv), mdv))
    pn = neutral.T @ mdv
    proj = b.T @ mdv
    try:
        drift = np.real(np.einsum("ij,ij->j", np.conj(pn), np.linalg.solve(neutral.T @ m @ neutral, pn)))
        energy = total - drift
        rigid = np.real(np.einsum("ij,ij->j", np.conj(proj), np.linalg.solve(b.T @ m @ b, proj)))
        w_rigid = axes.rigid_nutation_frequency(w=w)
    except (np.linalg.LinAlgError, ZeroDivisionError):  # e.g. moments of 1e-308: their products underflow
        raise SloshModelError(
            f"{sm.source}: the stack's principal moments {np.array2string(axes.moments, precision=4)} kg m^2 "
            "are out of any physical range (their products under- or overflow): no nutation mode can be "
            "identified") from None
    candidate = (lam.imag > 1e-9 * max(1.0, w)) & (energy > 1e-9 * total)  # not a rounding residue
    score = rigid / np.where(candidate, energy, 1.0)
    candidate &= np.isfinite(score)
    if not candidate.any():
        raise SloshModelError(f"{sm.source}: no oscillatory nutation mode found at {w:.6g} rad/s")
    best = int(np.argmax(np.where(candidate, score, -1.0)))
    # modes as rigid as the best (e.g. a slow tilt of a soft pendulum with the whole stack, once the
    # stack's translation is out of the energy): the one nearest the rigid nutation frequency
    near = candidate & (score >= NEAR_BEST * score[best])
    if near.sum() > 1 and w_rigid > 0:
        miss = np.abs(np.log(np.maximum(np.abs(lam.imag), 1e-300) / w_rigid))
        best = int(np.argmin(np.where(near, miss, np.inf)))
    best_score = float(score[best])
    lk = lam[best]
    tau = np.inf if lk.real == 0 else 1.0 / lk.real
    return LinearResult(w, a, lam, vec, best, float(tau), float(abs(lk.imag)), best_score, w_rigid, eq,
                        eig_error)
