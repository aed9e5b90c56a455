"""Time-domain simulation of the spinning stack (the paper's method): RKMK on the Lie group."""
from __future__ import annotations

import functools
import math

import numpy as np
import pinocchio as pin

from .equilibrium import spring_cut_crossed, spring_singularity
from .errors import SloshModelError, finite_numbers
from .history import History
from .expint import ETD4, deviation_matrix
from .integrate import RKMK, AdaptiveRKMK, LieChart, tableau
from .pivot import rotation_vectors, spring_energy
from .so3 import quaternion_logs
from .progress import Progress
from .spin import nutation_angles
from .steady import SteadySpin
from .stepcontrol import FixedSteps, StepLadder, Tolerance
from .urdf import ROOT_Q, ROOT_V, SloshModel

#: h * |lambda_max| per integrator: the step is chosen from the model's fastest mode. At these values the
#: integrator's own amplitude error on the nutation mode is < 1e-4 of the physical growth rate for the
#: bundled models (tests/test_integrator.py proves convergence), and with zero damping energy and
#: momentum drift < 1e-8 over 1000 s (tests/test_conservation.py). Larger rk8 factors fit the bundled
#: taus just as well (1.0: to 1e-8) but fail the health tolerances on random stacks with large motions
#: (tests/test_properties.py at 0.6), so 0.4 stays the default; pass dt= to go faster.
STEP_FACTOR = {"rk4": 0.1, "rk8": 0.4}

#: The integrators: "etd4" (:mod:`slosh_pin.expint`, exponential about steady spin: no stiff mode limits
#: its step), "rk8" (DOP853 RKMK), "rk4". "auto" (the default) reads the linearisation's spectrum and the
#: run: a stiff stack (|lambda|max > STIFF_RATIO max(w, nutation frequency): a fast damped pivot mode),
#: or an error-controlled run from a small nutation (ETD_SMALL_DEG, the time constants), gets
#: error-controlled etd4, any other run rk8 (:func:`choose_integrator`; benchmarks/bench_stacks.py).
INTEGRATORS = ("auto", "etd4", "rk8", "rk4")
STIFF_RATIO = 10.0

#: Default relative tolerance of the error-controlled step: the embedded error estimate of a step, over
#: the size of the state's deviation from steady spin. At this value the integrator's spurious growth
#: rate is < 0.05% of 1/tau on the bundled models and generated stacks (tests/test_integrator.py) and
#: energy and momentum of undamped runs stay within 1e-8 over 1000 s (tests/test_conservation.py).
DEFAULT_RTOL = 1e-4

#: The tolerance of a run given neither dt nor rtol (rk8; a stiff stack's etd4 keeps DEFAULT_RTOL):
#: tighter than the time constants', whose short runs measure their own integration error, because a
#: long run's angular momentum adds up every step's error. 3000 s of the bundled models from 1 deg:
#: |H| within 6e-8 at 8, 4 and 1 samples per spin (steps up to one sample interval, 0.125-1 s); at
#: 1e-4 and 1e-5, 4 and 1 samples per spin let rk8 take 0.25-0.5 s steps and |H| drifted past
#: MOMENTUM_RTOL within 340-2500 s (session 13). At 8 samples per spin it costs the same as 1e-4
#: (steps of one sample interval either way): 3.6x fewer steps than rk8's old fixed default.
SIMULATE_RTOL = 1e-6

#: etd4 and adaptive rk8 hold each step's error below rtol times the deviation from steady spin plus
#: ATOL_FRACTION rtol times the steady-spin state (|v_eq|): the deviation keeps the growth rate right, the absolute part
#: keeps energy and momentum within the health tolerances of long runs with large nutation.
ATOL_FRACTION = 1e-4

#: etd4's largest step: 2^ETD_HIGHEST sample intervals (two spins at the default 8 samples per spin);
#: the samples inside a longer step come from its dense output (ETD4.dense_many), so the history keeps
#: its sample rate whatever the step. Few time-constant runs reach it: on 300 random stacks (session 11)
#: 3 took two-spin steps (25 steps, 21 of them one long run) and 3 tried one and had it rejected; the
#: rest climb to one spin at most. At 4 spins the dense samples (order 3 inside the step) added ripple to
#: the fit of a products-of-inertia stack (measured).
ETD_HIGHEST = 4



def default_step(spin: SteadySpin, integrator: str = "rk8") -> float:
    """Step (s) = STEP_FACTOR / max(|lambda|_max of the steady spin's linearisation, w)."""
    return STEP_FACTOR[integrator] / max(spin.linearize(refuse_unstable=False).fastest_rate, spin.w)


#: A run longer than this many steps is refused up front (1e8 steps of ~0.3 ms: over 8 hours).
MAX_STEPS = 10**8
#: A run whose history (allocated up front, every sample's state, energy, momenta and joint angles) would
#: take more than this many bytes is refused up front too: an error-controlled run has no step count to
#: refuse, and 1e12 s of it once asked numpy for 58 TiB (4 GiB: 1.3e7 samples of a one-tank stack, 18
#: days of simulated time at 60 rpm and 8 samples per spin).
MAX_HISTORY_BYTES = 4 * 2**30

#: Health checks of every run (see docs/hardening.md, "Numerical health"). A run that breaks one stops with a
#: SloshModelError saying when (t, step) and what, instead of returning garbage. The limits are far
#: above what a healthy run reaches (measured: docs/hardening.md) and far below what a diverging one reaches
#: within a few steps, so they neither trip on long healthy runs nor let garbage through.
#: | |quaternion| - 1 | of the core's or any slosh joint's quaternion (RKMK keeps them unit to ~1e-15).
QUATERNION_TOL = 1e-9
#: Energy may not rise above its running minimum by more than ENERGY_RTOL |E(0)| (dampers only
#: dissipate; with all damping zero it may not move by more than that either way).
ENERGY_RTOL = 1e-6
#: Angular momentum about the CM may not move by more than MOMENTUM_RTOL |H(0)| (no external torque).
MOMENTUM_RTOL = 1e-6
#: A sprung slosh joint this fraction of the way to its spring law's singular set is near it (_Health).
NEAR_CUT = 0.9
#: The same for the Euler law's gimbal lock, which stiffens the spring (torque ~ 1 / cos b) well before
#: b = 90 deg: at 0.75 (67.5 deg) 2.6x, at 79 deg, 5x (a random stack of tests/test_properties.py failed
#: there at every step down to 1/16 of the default).
NEAR_GIMBAL = 0.75


class _Health:
    """The divergence checks of one run: finite state and unit quaternions every step, energy and
    momentum at every recorded sample (their values are computed for the history anyway)."""

    def __init__(self, spin: SteadySpin, h: float, n_steps: int | None, dt_given: bool, integrator: str,
                 rtol: float | None = None):
        sm = spin.sm
        self.spin, self.sm, self.h, self.n_steps, self.rtol = spin, sm, h, n_steps, rtol
        self.t = 0.0  # the clock of the step just taken (the stepping loop sets t and h)
        self.dt_given, self.integrator = dt_given, integrator
        # (name, q slice, v slice) of the core's free-flyer and of every slosh joint
        self.parts = [("core body (free-flyer)", ROOT_Q, ROOT_V)] + [
            (f"slosh joint {j.name!r}", j.q_slice, j.v_slice) for j in sm.slosh]
        self.quat_start = [s.start for _, s in sm.quaternions]  # each quaternion's first index in q
        self.damped = any(c > 0 for j in sm.slosh for c in j.damping)
        self.e0 = self.e_min = self.t_min = self.h0 = None
        self.h0_norm = 0.0  # |H| of the first sample (set there)
        self.q_prev = None  # the pose at the previous sample

    def where(self, k: int) -> str:
        """'t = .. s (step k of n, dt = .. s, integrator)' of the step just taken (the loop keeps t, h)."""
        steps = f"step {k} of {self.n_steps}" if self.n_steps else f"step {k}"
        tol = f", rtol = {self.rtol:g}" if self.rtol else ""
        return f"t = {self.t:.6g} s ({steps}, dt = {self.h:.6g} s, {self.integrator}{tol})"

    def fail(self, k: int, what: str, q: np.ndarray | None = None) -> SloshModelError:
        near_cut = self._near_cut(q)
        if near_cut:
            # a step cannot fix this: the spring's potential itself is not smooth there
            return SloshModelError(f"{self.sm.source}: simulation stopped at {self.where(k)}: {what}: {near_cut}")
        hint = "try a smaller dt" + (" or rtol" if self.rtol else "")
        if self.integrator in STEP_FACTOR and not self.rtol:
            try:  # how the step compares with the fastest mode of steady spin (the default step's rule)
                rate = self.spin.linearize(refuse_unstable=False).fastest_rate
                hint += (f" (this one is {self.h * rate:.3g} / |lambda|max, the default "
                         f"{STEP_FACTOR[self.integrator]} / |lambda|max)")
            except SloshModelError:
                pass
        if not self.dt_given:
            hint += "; at the default step, the motion has left the small-angle regime it is sized for"
        return SloshModelError(
            f"{self.sm.source}: simulation stopped at {self.where(k)}: {what}: the integration has diverged "
            f"or lost accuracy; {hint}")

    def _near_cut(self, q) -> str:
        """Why a failure is the pivot spring's fault: a sprung joint close to its spring law's singular
        set (the rotation vector's cut at pi, the Euler angles' gimbal lock), where the spring torque
        jumps or blows up whatever the step."""
        if q is None or not np.isfinite(q).all():
            return ""
        why = spring_singularity(self.sm, q, NEAR_CUT, NEAR_GIMBAL)
        if not why and self.q_prev is not None:  # near it at the last sample, or passed through it since
            why = (spring_singularity(self.sm, self.q_prev, NEAR_CUT, NEAR_GIMBAL)
                   or spring_cut_crossed(self.sm, self.q_prev, q))
        return why + (": the spring model does not hold there (give the swirl axis some damping or "
                      "stiffness, or start closer to rest)" if why else "")

    def finite(self, k: int, q: np.ndarray, v: np.ndarray, q_before: np.ndarray | None = None) -> None:
        """The state is finite, or SloshModelError naming the parts that are not (the loop calls it for a
        step whose state failed its own finiteness test)."""
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            bad = [name for name, iq, iv in self.parts
                   if not (np.isfinite(q[iq]).all() and np.isfinite(v[iv]).all())]
            raise self.fail(k, f"non-finite (NaN/inf) state of the {', '.join(bad)}", q_before)

    def first_failure(self, rec, a: int, b: int) -> int:
        """The first of rows a..b-1 of the recorder that are a step's own end state (rec.k >= 0) whose
        :meth:`sample` checks fail, else b: the same tests as arrays over the batch (the first such row
        ever sets the references, through :meth:`sample` itself)."""
        rows = rec.step_rows(a, b)
        if len(rows) and self.e0 is None:
            self.fail_at(rec, int(rows[0]))  # sets e0, H0 (or raises on a bad quaternion)
            rows = rows[1:]
        if not len(rows):
            return b
        q, energy = rec.q[rows], rec.e[rows]
        bad = np.zeros(len(rows), bool)
        for s in self.quat_start:
            bad |= np.abs(np.sqrt(np.einsum("ij,ij->i", q[:, s:s + 4], q[:, s:s + 4])) - 1.0) > QUATERNION_TOL
        scale = abs(self.e0)
        lowest = np.minimum.accumulate(np.concatenate(([self.e_min], energy)))[:-1]  # e_min before each row
        bad |= energy - lowest > ENERGY_RTOL * scale
        if not self.damped:
            bad |= self.e0 - energy > ENERGY_RTOL * scale
        bad |= np.linalg.norm(rec.h[rows] - np.asarray(self.h0), axis=1) > MOMENTUM_RTOL * self.h0_norm
        return int(rows[np.argmax(bad)]) if bad.any() else b

    def fail_at(self, rec, i: int) -> None:
        """:meth:`sample` of the recorder's row i, at its own step and clock (raises where it fails)."""
        self.t, self.h = float(rec.clock[i]), float(rec.hstep[i])
        before = rec.step_rows(0, i)
        if self.e0 is not None and len(before):  # the pose at the sample before it (the near-cut test)
            self.q_prev = rec.q[before[-1]].copy()
        self.sample(int(rec.k[i]), rec.q[i], float(rec.e[i]), rec.h[i])

    def passed(self, rec, a: int, b: int) -> None:
        """Rows a..b-1 passed: the running energy minimum and the last pose move on to them."""
        rows = rec.step_rows(a, b)
        if not len(rows):
            return
        energy = rec.e[rows]
        j = int(np.argmin(energy))
        if energy[j] < self.e_min:
            self.e_min, self.t_min = float(energy[j]), float(rec.clock[rows[j]])
        self.q_prev = rec.q[rows[-1]].copy()

    def sample(self, k: int, q: np.ndarray, energy: float, momentum: np.ndarray) -> None:
        """One step-end sample (through :meth:`fail_at`; :meth:`first_failure` runs the same tests on a
        batch): unit quaternions; energy never rises (nor moves, undamped); momentum constant."""
        qs = q.tolist()
        dev = [abs(math.sqrt(sum(x * x for x in qs[a:a + 4])) - 1.0) for a in self.quat_start]
        if max(dev) > QUATERNION_TOL:
            i = int(np.argmax(dev))
            raise self.fail(k, q=q, what=f"the quaternion of the {self.parts[i][0]} has norm "
                                         f"{1 + dev[i]:.12g} (drift {dev[i]:.3g} > {QUATERNION_TOL:g})")
        t = self.t
        if self.e0 is None:
            self.e0 = self.e_min = energy
            self.t_min, self.h0, self.q_prev = t, momentum.tolist(), q.copy()
            self.h0_norm = math.hypot(*self.h0)
            return
        scale = abs(self.e0)
        rise = energy - self.e_min
        if rise > ENERGY_RTOL * scale:
            why = " with damping on (the dampers can only dissipate)" if self.damped else ""
            raise self.fail(k, q=q, what=(
                f"energy rose from {self.e_min:.12g} J (t = {self.t_min:.6g} s) to {energy:.12g} J, "
                f"{rise / scale:.3g} of E(0) > ENERGY_RTOL = {ENERGY_RTOL:g}{why}"))
        fall = self.e0 - energy
        if not self.damped and fall > ENERGY_RTOL * scale:
            raise self.fail(k, q=q, what=(
                f"energy fell from {self.e0:.12g} J to {energy:.12g} J with zero damping ({fall / scale:.3g} "
                f"of E(0) > ENERGY_RTOL = {ENERGY_RTOL:g}; it is conserved)"))
        if energy < self.e_min:
            self.e_min, self.t_min = energy, t
        dh = math.dist(momentum.tolist(), self.h0)
        h0 = self.h0_norm
        if dh > MOMENTUM_RTOL * h0:
            raise self.fail(k, q=q, what=(
                f"angular momentum about the CM moved by {dh:.4g} N m s, {dh / h0:.3g} of |H(0)| > "
                f"MOMENTUM_RTOL = {MOMENTUM_RTOL:g} (no external torque acts: it is conserved)"))
        self.q_prev = q.copy()


def _real(x) -> float:
    """x as a finite float, or NaN (which fails every comparison) when it is not one."""
    try:
        f = float(x)
    except (TypeError, ValueError):
        return math.nan
    return f if math.isfinite(f) else math.nan


def _check_start(sm: SloshModel, name: str, x, size: int) -> np.ndarray:
    return finite_numbers(x, size, f"{sm.source}: {name}")


def simulate(sm: SloshModel, rpm: float = 60.0, nutation_deg: float = 1.0, duration: float = 3000.0,
             dt: float | None = None, integrator: str = "auto", samples_per_spin: float = 8.0,
             stop_growth: float | None = 10.0, progress: bool = False,
             q0: np.ndarray | None = None, v0: np.ndarray | None = None, rtol: float | None = None,
             stop=None, start: str = "rate") -> History:
    """Simulate ``duration`` s of free spin from a ``nutation_deg`` initial nutation at ``rpm``.

    dt: a fixed integrator step (s). Without it the steps are error-controlled, with relative
    tolerance ``rtol`` (default :data:`SIMULATE_RTOL` for rk8, :data:`DEFAULT_RTOL` for etd4;
    :mod:`slosh_pin.stepcontrol`): rk8 with DOP853's embedded estimates, its steps at most one sample
    interval, or etd4 on a stiff stack or from within ETD_SMALL_DEG while the nutation stays near
    steady spin (:func:`choose_integrator`); rk4, which has no estimate, at :func:`default_step` (until
    session 13 a run without dt or rtol took rk8 at :func:`default_step`, 3-4x the steps on the bundled
    models). integrator: one of :data:`INTEGRATORS` ("auto": see there). samples_per_spin: recording
    rate (history memory is bounded by it, never every stage; a history over
    :data:`MAX_HISTORY_BYTES` is refused up front). stop_growth: stop early once the nutation angle has
    grown (or decayed) by this
    factor from its initial value (keeps a fit in the small-angle regime); None runs the full duration.
    stop: a callable (History of the samples so far, arrays viewed not copied) -> bool, asked every
    few percent of the run: True ends it (the time-constant fit's precision rule,
    :func:`slosh_pin.fit.precise_enough`). q0, v0: start from this state
    instead; start: without them, "rate" (the paper's transverse rate on steady spin) or "mode" (on
    the linearisation's nutation mode, :data:`STARTS`). progress: a progress bar (off a terminal, a line every few seconds:
    :mod:`slosh_pin.progress`).

    The run starts from steady spin about the relative equilibrium (:mod:`slosh_pin.equilibrium`: the
    neutral pose unless the spin pulls a slosh body out of it) and is checked as it goes (finite state,
    unit quaternions, energy never rising, momentum constant: :data:`ENERGY_RTOL` and friends); a run
    that fails a check stops with a :class:`SloshModelError` saying when and what.
    """
    return simulate_spin(SteadySpin.from_rpm(sm, rpm), nutation_deg=nutation_deg, duration=duration, dt=dt,
                         integrator=integrator, samples_per_spin=samples_per_spin, stop_growth=stop_growth,
                         progress=progress, q0=q0, v0=v0, rtol=rtol, stop=stop, start=start)


def stiffness_ratio(lin, w: float) -> float:
    """|lambda|max / max(w, nutation frequency) of a linearisation: how far its fastest mode is beyond
    the motion a fit needs resolved."""
    return lin.fastest_rate / max(w, lin.frequency_rad_s)


#: "auto" also picks etd4 on a non-stiff stack for an error-controlled run (rtol) that starts within
#: ETD_SMALL_DEG of steady spin (the time-constant runs: 0.02 deg): its remainder N(z) is then tiny, so
#: its steps span a spin or more (dense output fills the samples) and it is 2-3x faster than rk8
#: (measured on the bundled models and benchmarks/bench_stacks.py's stacks); from ~0.3-1 deg on, N(z)
#: sets its step and rk8 is as fast or faster. Its integration error, including any it owes to L, is
#: part of the energy fit's error bar (slosh_pin.fit.integration_error). Only at tolerances looser than
#: ETD_TIGHTEST_RTOL: its error estimate is O(h^3), rk8's O(h^8), so tight tolerances cost etd4 more
#: steps (measured, rtol 1e-6: etd4 20-72 ms, rk8 21-30 ms on three non-stiff stacks; 1e-5: mixed).
ETD_SMALL_DEG = 0.2
ETD_TIGHTEST_RTOL = 1e-5
#: ... and only when the nutation cannot grow beyond this (deg) within the run (its stop_growth, or
#: exp(duration / tau) of the linearisation, whichever is smaller): 10,000 s of the Triana pendulum
#: from 0.01 deg with no stop_growth grew to 4.4 deg, and etd4's angular momentum drifted past
#: MOMENTUM_RTOL at 9,750 s; from 0.1 and 0.2 deg with stop_growth 10 (to 1 and 2 deg) the Triana
#: pendulum and slug runs stay healthy (measured, session 13).
ETD_LARGEST_DEG = 2.0
#: On a stiff stack "auto" takes etd4 only while the nutation cannot grow past this (deg; a run from a
#: given state, whose nutation is not known, keeps etd4), else rk8, whose adaptive steps follow the
#: stiff modes: etd4's momentum drift grows with the amplitude (its remainder N(z) does). Measured
#: (session 13, etd4 at DEFAULT_RTOL): the benchmark's heavily damped stack (stiffness ratio 286) from
#: 1 deg to 10 deg, |H| within 9e-8; past ~21 deg it broke MOMENTUM_RTOL (and at rtol 1e-5 and 1e-6
#: too, later: at 1e-6 by 3648 s); an independent review's four-tank stack (ratio 11) broke it at
#: 1687 s on its way from 2 to 100 deg, where rk8 at SIMULATE_RTOL runs it in 3.1 s, |H| within 2e-11.
ETD_STIFF_LARGEST_DEG = 10.0


def nutation_growth(lin, duration: float, stop_growth: float | None) -> float:
    """The largest factor the nutation can grow by in a run of ``duration`` s: its ``stop_growth``
    (None: none), or exp(duration / tau) of the linearisation if smaller (1 when the nutation decays)."""
    growth = math.inf if stop_growth is None else float(stop_growth)
    tau = getattr(lin, "tau_s", math.nan)
    if math.isfinite(tau) and tau != 0:
        growth = min(growth, math.exp(min(float(duration) / tau, 700.0)) if tau > 0 else 1.0)
    return growth


def choose_integrator(integrator: str, lin, w: float, dt, rtol, nutation_deg: float = math.inf,
                      growth: float = 10.0) -> str:
    """The scheme "auto" stands for (see :data:`INTEGRATORS`), when steady spin is stable but for the
    nutation (etd4's steps are sized for motion near it; a stack that tips away from it gets rk8) and
    no fixed dt is given: etd4 on a stiff stack whose nutation cannot grow past
    :data:`ETD_STIFF_LARGEST_DEG`, or for an error-controlled run (rtol looser than
    :data:`ETD_TIGHTEST_RTOL`) from within :data:`ETD_SMALL_DEG` (``nutation_deg``, deg; inf for a run
    from a given state) whose nutation cannot grow by more than ``growth`` (:func:`nutation_growth`)
    beyond :data:`ETD_LARGEST_DEG`; else rk8 (error-controlled: :func:`simulate_spin` gives a run
    without dt or rtol :data:`SIMULATE_RTOL`)."""
    if integrator != "auto":
        return integrator
    if dt is None and lin is not None and not lin.unstable_modes.size:
        reach = nutation_deg * growth  # deg: the largest nutation the run can reach (inf: not known)
        if stiffness_ratio(lin, w) > STIFF_RATIO and (math.isinf(nutation_deg) or reach <= ETD_STIFF_LARGEST_DEG):
            return "etd4"
        if (rtol is not None and rtol > ETD_TIGHTEST_RTOL and nutation_deg <= ETD_SMALL_DEG
                and reach <= ETD_LARGEST_DEG):
            return "etd4"
    return "rk8"


def _check_options(sm, duration, integrator, samples_per_spin, stop_growth, rtol) -> None:
    if not _real(duration) > 0:
        raise SloshModelError(f"{sm.source}: duration={duration!r}: must be finite and > 0 s")
    if integrator not in INTEGRATORS:
        raise SloshModelError(f"{sm.source}: integrator={integrator!r}: choose one of {', '.join(INTEGRATORS)}")
    if not _real(samples_per_spin) > 0:
        raise SloshModelError(f"{sm.source}: samples_per_spin={samples_per_spin!r}: must be finite and > 0")
    if stop_growth is not None and not _real(stop_growth) > 1:
        raise SloshModelError(f"{sm.source}: stop_growth={stop_growth!r}: must be None or a factor > 1")
    if rtol is not None and not 1e-14 <= _real(rtol) <= 1e-1:
        raise SloshModelError(f"{sm.source}: rtol={rtol!r}: must be a number in [1e-14, 0.1]")
    if rtol is not None and integrator == "rk4":
        raise SloshModelError(f"{sm.source}: rtol={rtol!r}: rk4 has no error estimate (fixed dt only)")


#: How a run starts when no (q0, v0) is given: "rate" (the paper's: steady spin plus a transverse rate
#: on the rigid stack) or "mode" (steady spin displaced along the linearisation's nutation mode,
#: :meth:`slosh_pin.steady.SteadySpin.mode_state`: the slosh modes are not rung).
STARTS = ("rate", "mode")


def _start(spin: SteadySpin, nutation_deg: float, need_lin: bool, q0, v0, start: str = "rate"):
    """(linearisation or None, equilibrium, q0, v0, start used: "mode", "rate" or "state" for a given
    (q0, v0)): steady spin about the relative equilibrium the
    linearisation settles on (the neutral pose unless a slosh body is pulled out of it or tips over
    from it: slosh_pin.equilibrium), with the spin axis of that pose, or the given start state. A slosh
    mode that grows there is not refused: the run shows what happens."""
    sm = spin.sm
    try:
        lin = spin.linearize(refuse_unstable=False)
    except SloshModelError:
        if need_lin:  # the default step and scheme are chosen from the linearisation
            raise
        # no nutation mode to linearise (e.g. spin about the intermediate axis): still simulate, from the
        # equilibrium the spin pulls the slosh bodies to, and let the run show what happens
        lin = None
    eq = spin.equilibrium
    if q0 is None or v0 is None:
        if start == "mode" and lin is not None:
            return (lin, eq, *spin.mode_start(nutation_deg))
        return (lin, eq, *eq.initial_state(sm, nutation_deg), "rate")
    q0 = _check_start(sm, "q0", q0, sm.model.nq)
    v0 = _check_start(sm, "v0", v0, sm.model.nv)
    for _, s in sm.quaternions:
        if abs(np.linalg.norm(q0[s]) - 1.0) > QUATERNION_TOL:
            raise SloshModelError(f"{sm.source}: q0[{s.start}:{s.stop}]: quaternion norm "
                                  f"{np.linalg.norm(q0[s]):.12g}, must be 1")
    return lin, eq, q0, v0, "state"


def simulate_spin(spin: SteadySpin, nutation_deg: float = 1.0, duration: float = 3000.0,
                  dt: float | None = None, integrator: str = "auto", samples_per_spin: float = 8.0,
                  stop_growth: float | None = 10.0, progress: bool = False,
                  q0: np.ndarray | None = None, v0: np.ndarray | None = None, rtol: float | None = None,
                  stop=None, start: str = "rate") -> History:
    """:func:`simulate` of a :class:`~slosh_pin.steady.SteadySpin` (its equilibrium and linearisation
    are reused, not rebuilt); ``start``: one of :data:`STARTS` (without q0, v0)."""
    sm, w = spin.sm, spin.w
    _check_options(sm, duration, integrator, samples_per_spin, stop_growth, rtol)
    if start not in STARTS:
        raise SloshModelError(f"{sm.source}: start={start!r}: choose one of {', '.join(STARTS)}")
    lin, eq, q0, v0, started = _start(spin, nutation_deg, dt is None, q0, v0, start)
    from_state = started == "state"  # the user's state: no steady spin to refer Q to
    name = choose_integrator(integrator, lin, w, dt, rtol, math.inf if from_state else _real(nutation_deg),
                             nutation_growth(lin, duration, stop_growth))
    if rtol is None and dt is None and name == "rk8":  # error control unless a step is given
        rtol = SIMULATE_RTOL
    if name == "etd4" and lin is None:
        raise SloshModelError(f"{sm.source}: integrator='etd4' needs the steady-spin linearisation, which "
                              "this stack has none of: use rk8")
    sample = 2 * math.pi / w / float(samples_per_spin)
    step, clock, h0 = _stepper(spin, name, lin, eq, dt, rtol, duration, sample)
    fixed = isinstance(clock, FixedSteps)
    health = _Health(spin, h0, clock.end if fixed else None, dt is not None, name,
                     None if fixed else (rtol or DEFAULT_RTOL))
    n_rec = (clock.end // clock.every + 2) if fixed else int(clock.end // clock.ticks_per_sample) + 2
    nbytes = n_rec * _Recorder.row_bytes(sm.model.nq, sm.model.nv, spin.dynamics.pivots.n)
    if nbytes > MAX_HISTORY_BYTES:
        raise SloshModelError(f"{sm.source}: duration={duration!r} s at {float(samples_per_spin):g} samples per spin "
                              f"records {n_rec:.3g} samples, {nbytes / 2**30:.3g} GiB of history (more than "
                              f"MAX_HISTORY_BYTES = {MAX_HISTORY_BYTES / 2**30:g} GiB): shorten the run or "
                              "record fewer samples per spin")
    steady = (math.nan, math.nan) if from_state else (spin.reference[0], spin.reference[2])
    rec = _Recorder(sm, spin.dynamics, eq.axes.spin, n_rec, w, name, steady, started)
    bar = _progress(progress, duration, sm.name)
    try:
        h_max = _run(step, clock, health, rec, q0, v0, stop_growth, stop, bar)
    finally:
        if bar is not None:
            bar.close()
    return rec.history(h0 if fixed else h_max)


def _fixed_step(sm, dt) -> float:
    try:
        h = float(dt)
    except (TypeError, ValueError):
        raise SloshModelError(f"{sm.source}: dt={dt!r}: not a number") from None
    if not (math.isfinite(h) and h > 0):
        raise SloshModelError(f"{sm.source}: dt={dt!r}: must be finite and > 0 s")
    return h


def _stepper(spin: SteadySpin, name, lin, eq, dt, rtol, duration, sample):
    """(step(q, v, h) -> (q, v, error ratio), clock, first step h) of one run."""
    sm, dyn, w = spin.sm, spin.dynamics, spin.w
    model = sm.model
    if dt is None and name in STEP_FACTOR and rtol is None:  # rk4 at its default fixed step (simulate_spin
        # gives rk8 without dt an rtol)
        dt = default_step(spin, name)
    if dt is not None:
        h = _fixed_step(sm, dt)
        n_steps = int(math.ceil(float(duration) / h - 1e-9))
        if n_steps > MAX_STEPS:
            raise SloshModelError(f"{sm.source}: duration={duration!r} s at dt = {h:.6g} s is {n_steps:.3g} "
                                  f"steps (more than MAX_STEPS = {MAX_STEPS:.0e}, days of CPU): shorten the run")
        clock = FixedSteps(h, n_steps, max(1, int(round(sample / h))))
        if name == "etd4":
            etd = ETD4(model, dyn.acceleration, eq.q, eq.v, deviation_matrix(lin.a, eq.v[:6]), dynamics=dyn)
            return (lambda q, v, h: etd.step(q, v, h)), clock, h
        fixed = RKMK(model, dyn.acceleration, h, tableau(name), LieChart(model))
        return (lambda q, v, h: (*fixed.step(q, v), 0.0)), clock, h
    tol = Tolerance(rtol or DEFAULT_RTOL, model.nv, w, float(np.linalg.norm(eq.v)),
                    ATOL_FRACTION * (rtol or DEFAULT_RTOL))
    if name == "etd4":
        lmat, grid = deviation_matrix(lin.a, eq.v[:6]), sample / 2
        etd = ETD4(model, dyn.acceleration, eq.q, eq.v, lmat, grid=grid, tables=spin.exponential_tables(lmat, grid),
                   dynamics=dyn)
        clock = StepLadder(sample, duration, etd.order, ETD_HIGHEST)
        # from the sample interval up, climbing only on a small error ratio: etd4's O(h^3) estimate dips at
        # some longer steps (measured: 0.78 at a one-spin step whose actual error was 7x the tolerance, on
        # an off-axis slug stack), and a run started at the top rung settled on one (2x faster, less right)
        clock.start(sample)
        return _Scheme(functools.partial(etd.step, norm=tol.of_deviations), etd.dense_many), clock, sample
    rk = AdaptiveRKMK(model, dyn.acceleration, LieChart(model))
    # rk8 steps stay within one sample interval: longer DOP853 steps pass its embedded estimate yet drift
    # Q by up to 5e-4 of 1/tau (fit.integration_error measures it), which the stop rule would then wait on
    clock = StepLadder(sample, duration, rk.order, 0)
    h0 = STEP_FACTOR["rk8"] / max(lin.fastest_rate, w) if lin is not None else sample / 64
    clock.start(h0)

    def step(q, v, h):
        # relative to the rates' deviation from steady spin, as etd4's (the growth rate lives there;
        # steady spin itself is integrated exactly), plus the absolute floor
        dev = tol.size(v - eq.v)
        return rk.step(q, v, h, lambda e: tol.ratio(e, dev))
    return _Scheme(step), clock, h0


class _Scheme:
    """A run's step ``(q, v, h) -> (q, v, error ratio)`` and its dense output ``dense(taus) -> [(q, v)]``
    at the offsets taus s into the last step taken (None: steps never span a sample)."""

    def __init__(self, step, dense=None):
        self.step, self.dense = step, dense

    def __call__(self, q, v, h):
        return self.step(q, v, h)


def _progress(progress: bool, duration: float, name: str):
    if not progress:
        return None
    return Progress(total=float(duration), unit="sim s", desc=f"simulate {name}")


#: consecutive rejected steps after which a run stops (a state the step control cannot make accurate)
MAX_REJECTED = 40


#: The caller's stop rule is checked at sample counts growing by this factor (from its own fewest,
#: ``stop.min_samples``: slosh_pin.fit.STOP_MIN_SAMPLES, 64 for a rule without one; after that first
#: look, next at ``stop.give_up_samples`` if later: slosh_pin.fit.GIVE_UP_MIN_SAMPLES): a check (a fit
#: of the whole history) costs as much as simulating 5-10 samples, and fewer looks at a fluctuating
#: error estimate are less likely to stop on a lucky one. At most 20% more samples than needed. With
#: the ripple fitted (slosh_pin.fit.ripple_tone) and a first check at 64, the default runs of 15 of 16
#: stacks measured stopped there, with 1.2x or 5% steps alike; an oblate one at 33.5 s against
#: 30.8 s with checks every 5%. (Before the ripple fit, checks every 20% ran 1.07-1.9x longer than
#: every 5%: found by review.)
CHECK_GROWTH = 1.2


class _Stops:
    """The early stops, judged at every recorded sample in order: the nutation left the stop_growth
    window, or the caller's ``stop(history)`` (checked at sample counts growing by CHECK_GROWTH) says
    the run has what it needs. The recorder derives its samples in batches (:meth:`_Recorder.derive`),
    so the judging runs over each batch's rows as they would have come one by one: a run stops at the
    same sample, and the rows past it are dropped."""

    def __init__(self, rec, stop_growth, stop, bar):
        self.rec, self.stop_growth, self.stop, self.bar = rec, stop_growth, stop, bar
        self.theta0 = None
        # the first check where the rule can first say yes (its fewest samples), else at 64
        self.next_check = max(1, int(getattr(stop, "min_samples", 64)))
        self.judged = 0  # rows judged so far

    def due(self) -> bool:
        """True when the rows recorded so far must be judged now (a stop-rule check, a full batch)."""
        rec = self.rec
        return (rec.count - self.judged >= FLUSH_ROWS
                or (self.stop is not None and rec.count >= self.next_check))

    def judge(self, health) -> bool:
        """Derive and judge the rows recorded since the last call (health checks on the steps' own end
        states among them); True when the run stops at one of them (the recorder is cut there)."""
        rec = self.rec
        first, end = self.judged, rec.count
        if first >= end:
            return False
        rec.derive(first, end)
        bad = health.first_failure(rec, first, end)  # the first row that fails its checks, else end
        if self.theta0 is None:
            self.theta0 = float(rec.nut[0])
        grow, theta0 = self.stop_growth, self.theta0
        for i in range(first, end):
            if i == bad:
                # the row's own check, with the energy minimum of the rows before it in this batch (an
                # independent review: without it, a rise after a dip was measured from the batch's start)
                health.passed(rec, first, i)
                health.fail_at(rec, i)  # raises with the row's own message
                # (not raised: the arrays' test and the row's own disagree at rounding; go on from it)
                bad = health.first_failure(rec, i + 1, end)
            if grow and theta0 > 0:
                ratio = rec.nut[i] / theta0
                if ratio > grow or ratio < 1.0 / grow:
                    return self._cut(i)
            # the caller's rule, never on the start alone (a run is asked after its first step, as before)
            if self.stop is not None and i > 0 and i + 1 >= self.next_check:
                # after an early first look, the next where the rule can also give up (then CHECK_GROWTH)
                self.next_check = max(int((i + 1) * CHECK_GROWTH) + 1, int(getattr(self.stop, "give_up_samples", 0)))
                rec.count = i + 1
                if self.stop(rec.snapshot()):
                    return self._cut(i)
                rec.count = end
        health.passed(rec, first, end)
        self.judged = end
        self._show(end - 1)
        return False

    def _cut(self, i: int) -> bool:
        self.rec.count = self.judged = i + 1
        self._show(i)
        return True

    def _show(self, i: int) -> None:
        if self.bar is not None:  # the progress bar, at the last row kept
            self.bar.update_to(float(self.rec.t[i]))


#: The recorder derives (and the stops judge) its samples in batches of at most this many rows, and at
#: every stop-rule check: a batch's energies, momenta, angles and health checks come from a few array
#: operations, where one sample at a time cost ~40 us of Python each (a batch costs ~0.3 ms plus ~8 us a
#: row: measured on the off-axis slug stack of benchmarks/bench_stacks.py, whose default run is then
#: judged in one batch at its first look, 40 samples, instead of three). A stop is never late (rows past
#: it are dropped, so a run that stops on its growth may have integrated up to this many samples more);
#: a failed energy, momentum or quaternion check is reported as at its own step, up to this many
#: samples later.
FLUSH_ROWS = 64


def _run(step, clock, health, rec, q, v, stop_growth, stop, bar) -> float:
    """The stepping loop: steps, health checks, samples (those inside a step longer than the sample
    interval from the scheme's dense output), early stops; returns the largest step taken up to the
    last sample kept."""
    q, v = q.copy(), v.copy()
    rec.record(0.0, q, v, 0, 0.0, 0.0, health.h)
    # the start is judged with the first batch (its checks set the references: the first row judged
    # first), not alone: a batch costs ~0.3 ms whatever its size, and nothing stops a run at its start
    stops = _Stops(rec, stop_growth, stop, bar)
    advance = step.step if isinstance(step, _Scheme) else step  # (one call less per step)
    k = rejected = 0
    h_max = 0.0
    # a diverging state is reported by the health checks, not by numpy's overflow warnings
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):  # (under: the finiteness dots)
        while not clock.done:
            j = clock.proposal()
            h = clock.h(j)
            health.h = h
            try:
                q1, v1, ratio = advance(q, v, h)
            # Pinocchio/numpy on a garbage state; ArithmeticError: the joints' float arithmetic (a zero
            # quaternion) in Python or in the C kernels, which raise what Python would
            except (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError) as e:
                if stops.judge(health):  # an earlier sample stops the run (or fails its checks) first
                    break
                # (the judge of a first batch moved t and h to the start's: this failure is the step's)
                health.t, health.h = clock.t + h, h
                raise health.fail(k + 1, f"the integrator step failed ({type(e).__name__}: {e})", q) from None
            # (two dot products are finite when every entry is; a huge finite state can overflow them,
            # so then the entries are looked at one by one)
            finite = math.isfinite(q1.dot(q1) + v1.dot(v1)) or (np.isfinite(q1).all() and np.isfinite(v1).all())
            if not clock.judge(j, ratio if finite else math.inf):
                rejected += 1
                if rejected < MAX_REJECTED:
                    continue
            k, rejected, h_max = k + 1, 0, max(h_max, h)
            q_before, q, v = q, q1, v1
            if not finite and stops.judge(health):  # as above
                break
            health.t, health.h = clock.t, h
            if not finite:  # (the test above: not again on every step)
                health.finite(k, q, v, q_before)  # raises, naming the parts that are not finite
            inside = clock.inside(h)
            if inside:  # outputs, never integrated on from: no health check of their own
                for (_, t), (qd, vd) in zip(inside, step.dense([tau for tau, _ in inside])):
                    rec.record(t, qd, vd, -1, clock.t, h_max, h)
            if clock.at_sample or clock.done:
                rec.record(clock.t, q, v, k, clock.t, h_max, h)
            if (stops.due() or clock.done) and stops.judge(health):
                break
            if k > MAX_STEPS:
                if stops.judge(health):
                    break
                health.t, health.h = clock.t, h
                raise health.fail(k, f"more than MAX_STEPS = {MAX_STEPS:.0e} steps", q)
    # a run of no step at all (a duration below half its first step: the clock ends at once) still
    # derives and checks its start (an independent review: its history came back as uninitialised memory)
    stops.judge(health)
    return float(rec.hmax[rec.count - 1])


class _Recorder:
    """The history of one run, allocated once: one row per recorded sample, never per stage. A sample
    is stored as (t, q, v) and its energy, momenta, angles and dissipation are derived later in
    batches (:meth:`derive`)."""

    @staticmethod
    def row_bytes(nq: int, nv: int, joints: int) -> int:
        """Bytes of history one sample takes (the arrays :meth:`__init__` allocates, per row), for a
        model of nq, nv and that many slosh joints."""
        return 8 * (5 + 6 + 6 * joints + nq + nv + 4)

    def __init__(self, sm: SloshModel, dyn: Dynamics, spin_axis: np.ndarray, n_rec: int, w: float,
                 integrator: str, steady: tuple[float, float], start: str = ""):
        self.sm, self.w, self.integrator, self.start = sm, w, integrator, start
        self.steady = steady  # (energy J, |H| N m s) of the steady spin started from, or NaNs
        self.dyn, self.spin_axis, self.pv = dyn, spin_axis, dyn.pivots
        self.axis = np.asarray(spin_axis, float)
        pv, model = self.pv, sm.model
        self.iv = np.concatenate([np.arange(i, i + 3) for i in pv.idx_v]) if pv.n else np.zeros(0, int)
        self.packed = np.array_equal(self.iv, np.arange(6, model.nv))
        self.t, self.nut, self.spin, self.e, self.power = (np.empty(n_rec) for _ in range(5))
        self.c = pv.damping.ravel()
        self.hp = np.empty((n_rec, 6))  # centroidal momentum rows (linear, angular)
        self.p, self.h = self.hp[:, :3], self.hp[:, 3:]
        self.th, self.om = np.empty((n_rec, pv.n, 3)), np.empty((n_rec, pv.n, 3))
        self.q, self.v = np.empty((n_rec, model.nq)), np.empty((n_rec, model.nv))
        # per row: the step it ends (-1: a dense output inside a step), the clock then (s), the largest
        # step so far (s): what a health failure reports, and the run's dt if it stops there
        self.k, self.clock, self.hmax, self.hstep = (np.empty(n_rec, int), np.empty(n_rec), np.empty(n_rec),
                                                     np.empty(n_rec))
        self.count = 0

    def record(self, t: float, q: np.ndarray, v: np.ndarray, k: int, clock: float, h_max: float,
               h: float) -> None:
        """Store the sample (t, q, v) of step k (-1: inside a step) of h s, the clock then at ``clock`` s."""
        i = self.count
        self.t[i], self.k[i], self.clock[i], self.hmax[i], self.hstep[i] = t, k, clock, h_max, h
        self.q[i], self.v[i] = q, v
        self.count += 1

    def step_rows(self, a: int, b: int) -> np.ndarray:
        """The indices among rows a..b-1 that are a step's own end state (the health checks' rows)."""
        return np.flatnonzero(self.k[a:b] >= 0) + a

    def derive(self, a: int, b: int) -> None:
        """Energy (J), momenta, nutation (rad), spin rate, joint angles and rates, dissipation (W) of
        rows a..b-1: Pinocchio's centroidal momentum and kinetic energy per row, the rest as arrays."""
        model, data, pv = self.sm.model, self.dyn.data, self.pv
        qs, vs = self.q[a:b], self.v[a:b]
        ke = np.empty(b - a)
        hp = self.hp
        for i in range(a, b):
            hp[i] = pin.computeCentroidalMomentum(model, data, self.q[i], self.v[i]).vector
            ke[i - a] = pin.computeKineticEnergy(model, data)
        if pv.n and pv.fast:
            theta = quaternion_logs(qs[:, pv.quat_index].reshape(-1, 4)).reshape(b - a, pv.n, 3)
            spring = 0.5 * np.einsum("rjk,jk,rjk->r", theta, pv.stiffness, theta)
        elif pv.n:  # a spring law without the vectorised path: row by row, its own law
            theta = np.array([rotation_vectors(pv, qi) for qi in qs])
            spring = np.array([spring_energy(pv, qi, th) for qi, th in zip(qs, theta)])
        else:
            theta, spring = np.zeros((b - a, 0, 3)), 0.0
        self.th[a:b] = theta
        self.e[a:b] = ke + spring
        self.spin[a:b] = vs[:, 3:6].dot(self.axis)
        self.nut[a:b] = nutation_angles(qs[:, 3:7], self.axis, self.h[a:b])
        om = vs[:, 6:] if self.packed else vs[:, self.iv]
        self.om[a:b] = om.reshape(b - a, pv.n, 3)
        self.power[a:b] = (om * om).dot(self.c)

    def history(self, h: float) -> History:
        """The run's History (copies: the unused tail is freed); h: its (largest) step, s."""
        return self._history(h, np.copy)

    def snapshot(self) -> History:
        """The samples so far as a History of views (for the stop rule: no copies)."""
        return self._history(math.nan, lambda a: a)

    def _history(self, h: float, take) -> History:
        n, sm = self.count, self.sm
        return History(
            t=take(self.t[:n]), nutation=take(self.nut[:n]), spin_rate=take(self.spin[:n]),
            energy=take(self.e[:n]), momentum=take(self.h[:n]), linear_momentum=take(self.p[:n]),
            joint_angles=take(self.th[:n]), joint_rates=take(self.om[:n]), q=take(self.q[:n]),
            v=take(self.v[:n]), spin_axis=self.spin_axis, joint_names=tuple(j.name for j in sm.slosh),
            model=sm.name, source=sm.source, w=self.w, dt=h, integrator=self.integrator,
            steady_energy=float(self.steady[0]), steady_momentum=float(self.steady[1]),
            dissipation=take(self.power[:n]), start=self.start)
