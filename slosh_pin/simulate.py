"""Time-domain simulation of the spinning stack (the paper's method): RKMK on the Lie group."""
from __future__ import annotations

import math

import numpy as np

from .equilibrium import spring_cut_crossed, spring_singularity
from .errors import SloshModelError, finite_numbers
from .history import History
from .integrate import RKMK, LieChart, tableau
from .pivot import rotation_vectors
from .spin import nutation_angle
from .steady import SteadySpin
from .urdf import SloshModel

#: h * |lambda_max| per integrator: the step is chosen from the model's fastest mode. At these values the
#: integrator's own amplitude error on the nutation mode is < 1e-4 of the physical growth rate for the
#: bundled models (tests/test_integrator.py proves convergence), and with zero damping energy and
#: momentum drift < 1e-8 over 1000 s (tests/test_conservation.py). Larger rk8 factors fit the bundled
#: taus just as well (1.0: to 1e-8) but fail the health tolerances on random stacks with large motions
#: (tests/test_properties.py at 0.6), so 0.4 stays the default; pass dt= to go faster.
STEP_FACTOR = {"rk4": 0.1, "rk8": 0.4}


def default_step(spin: SteadySpin, integrator: str = "rk8") -> float:
    """Step (s) = STEP_FACTOR / max(|lambda|_max of the steady spin's linearisation, w)."""
    return STEP_FACTOR[integrator] / max(spin.linearize(refuse_unstable=False).fastest_rate, spin.w)


#: A run longer than this many steps is refused up front (1e8 steps of ~0.3 ms: over 8 hours).
MAX_STEPS = 10**8

#: Health checks of every run (see README, "Numerical health"). A run that breaks one stops with a
#: SloshModelError saying when (t, step) and what, instead of returning garbage. The limits are far
#: above what a healthy run reaches (measured: README) and far below what a diverging one reaches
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

    def __init__(self, spin: SteadySpin, h: float, n_steps: int, dt_given: bool, integrator: str):
        sm = spin.sm
        self.spin, self.sm, self.h, self.n_steps = spin, sm, h, n_steps
        self.dt_given, self.integrator = dt_given, integrator
        # (name, q slice, v slice) of the core's free-flyer and of every slosh joint
        self.parts = [("core body (free-flyer)", slice(0, 7), slice(0, 6))] + [
            (f"slosh joint {j.name!r}", slice(j.idx_q, j.idx_q + 4), slice(j.idx_v, j.idx_v + 3))
            for j in sm.slosh]
        self.quat = np.array([np.arange(3, 7)] + [np.arange(j.idx_q, j.idx_q + 4) for j in sm.slosh])
        self.damped = any(c > 0 for j in sm.slosh for c in j.damping)
        self.e0 = self.e_min = self.t_min = self.h0 = None
        self.q_prev = None  # the pose at the previous sample

    def fail(self, k: int, what: str, q: np.ndarray | None = None) -> SloshModelError:
        near_cut = self._near_cut(q)
        if near_cut:
            # a step cannot fix this: the spring's potential itself is not smooth there
            return SloshModelError(
                f"{self.sm.source}: simulation stopped at t = {k * self.h:.6g} s (step {k} of "
                f"{self.n_steps}, dt = {self.h:.6g} s, {self.integrator}): {what}: {near_cut}")
        hint = "try a smaller dt"
        try:  # how the step compares with the fastest mode of steady spin (the default step's rule)
            rate = self.spin.linearize(refuse_unstable=False).fastest_rate
            hint += (f" (this one is {self.h * rate:.3g} / |lambda|max, the default "
                     f"{STEP_FACTOR[self.integrator]} / |lambda|max)")
        except SloshModelError:
            pass
        if not self.dt_given:
            hint += "; at the default step, the motion has left the small-angle regime it is sized for"
        return SloshModelError(
            f"{self.sm.source}: simulation stopped at t = {k * self.h:.6g} s (step {k} of {self.n_steps}, "
            f"dt = {self.h:.6g} s, {self.integrator}): {what}: the integration has diverged or lost "
            f"accuracy; {hint}")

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
        """Every step (a few microseconds against a step's ~0.3 ms): the state is finite."""
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            bad = [name for name, iq, iv in self.parts
                   if not (np.isfinite(q[iq]).all() and np.isfinite(v[iv]).all())]
            raise self.fail(k, f"non-finite (NaN/inf) state of the {', '.join(bad)}", q_before)

    def sample(self, k: int, q: np.ndarray, energy: float, momentum: np.ndarray) -> None:
        """Every recorded sample: unit quaternions; energy never rises (nor moves, undamped); momentum
        constant."""
        qq = q[self.quat]
        dev = np.abs(np.sqrt(np.einsum("ij,ij->i", qq, qq)) - 1.0)
        if dev.max() > QUATERNION_TOL:
            i = int(np.argmax(dev))
            raise self.fail(k, q=q, what=f"the quaternion of the {self.parts[i][0]} has norm "
                                         f"{1 + dev[i]:.12g} (drift {dev[i]:.3g} > {QUATERNION_TOL:g})")
        t = k * self.h
        if self.e0 is None:
            self.e0 = self.e_min = energy
            self.t_min, self.h0, self.q_prev = t, momentum.copy(), q.copy()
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
        dh = float(np.linalg.norm(momentum - self.h0))
        h0 = float(np.linalg.norm(self.h0))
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
             dt: float | None = None, integrator: str = "rk8", samples_per_spin: float = 8.0,
             stop_growth: float | None = 10.0, progress: bool = False,
             q0: np.ndarray | None = None, v0: np.ndarray | None = None) -> History:
    """Simulate ``duration`` s of free spin from a ``nutation_deg`` initial nutation at ``rpm``.

    dt: integrator step (s), default :func:`default_step`. samples_per_spin: recording rate (history
    memory is bounded by it, never every stage). stop_growth: stop early once the nutation angle has
    grown (or decayed) by this factor from its initial value (keeps a fit in the small-angle regime);
    None runs the full duration. q0, v0: start from this state instead.

    The run starts from steady spin about the relative equilibrium (:mod:`slosh_pin.equilibrium`: the
    neutral pose unless the spin pulls a slosh body out of it) and is checked as it goes (finite state,
    unit quaternions, energy never rising, momentum constant: :data:`ENERGY_RTOL` and friends); a run
    that fails a check stops with a :class:`SloshModelError` saying when and what.
    """
    return simulate_spin(SteadySpin.from_rpm(sm, rpm), nutation_deg=nutation_deg, duration=duration, dt=dt,
                         integrator=integrator, samples_per_spin=samples_per_spin, stop_growth=stop_growth,
                         progress=progress, q0=q0, v0=v0)


def _check_options(sm: SloshModel, duration, integrator, samples_per_spin, stop_growth) -> None:
    if not _real(duration) > 0:
        raise SloshModelError(f"{sm.source}: duration={duration!r}: must be finite and > 0 s")
    if integrator not in STEP_FACTOR:
        raise SloshModelError(f"{sm.source}: integrator={integrator!r}: choose one of {', '.join(STEP_FACTOR)}")
    if not _real(samples_per_spin) > 0:
        raise SloshModelError(f"{sm.source}: samples_per_spin={samples_per_spin!r}: must be finite and > 0")
    if stop_growth is not None and not _real(stop_growth) > 1:
        raise SloshModelError(f"{sm.source}: stop_growth={stop_growth!r}: must be None or a factor > 1")


def _start(spin: SteadySpin, nutation_deg: float, dt, q0, v0):
    """(equilibrium, q0, v0): steady spin about the relative equilibrium the
    linearisation settles on (the neutral pose unless a slosh body is pulled out of it or tips over
    from it: slosh_pin.equilibrium), with the spin axis of that pose, or the given start state. A slosh
    mode that grows there is not refused: the run shows what happens."""
    sm = spin.sm
    try:
        spin.linearize(refuse_unstable=False)
    except SloshModelError:
        if dt is None:  # the default step is sized from the linearisation
            raise
        # no nutation mode to linearise (e.g. spin about the intermediate axis): still simulate, from the
        # equilibrium the spin pulls the slosh bodies to, and let the run show what happens
    eq = spin.equilibrium
    if q0 is None or v0 is None:
        return (eq, *eq.initial_state(sm, nutation_deg))
    q0 = _check_start(sm, "q0", q0, sm.model.nq)
    v0 = _check_start(sm, "v0", v0, sm.model.nv)
    for i in [3] + [j.idx_q for j in sm.slosh]:
        if abs(np.linalg.norm(q0[i:i + 4]) - 1.0) > QUATERNION_TOL:
            raise SloshModelError(f"{sm.source}: q0[{i}:{i + 4}]: quaternion norm "
                                  f"{np.linalg.norm(q0[i:i + 4]):.12g}, must be 1")
    return eq, q0, v0


def simulate_spin(spin: SteadySpin, nutation_deg: float = 1.0, duration: float = 3000.0,
                  dt: float | None = None, integrator: str = "rk8", samples_per_spin: float = 8.0,
                  stop_growth: float | None = 10.0, progress: bool = False,
                  q0: np.ndarray | None = None, v0: np.ndarray | None = None) -> History:
    """:func:`simulate` of a :class:`~slosh_pin.steady.SteadySpin` (its equilibrium and linearisation
    are reused, not rebuilt)."""
    sm, w = spin.sm, spin.w
    _check_options(sm, duration, integrator, samples_per_spin, stop_growth)
    eq, q0, v0 = _start(spin, nutation_deg, dt, q0, v0)
    axes = eq.axes
    try:
        h = default_step(spin, integrator) if dt is None else float(dt)
    except (TypeError, ValueError):
        raise SloshModelError(f"{sm.source}: dt={dt!r}: not a number") from None
    if not (math.isfinite(h) and h > 0):
        raise SloshModelError(f"{sm.source}: dt={dt!r}: must be finite and > 0 s")
    dyn = spin.dynamics
    stepper = RKMK(sm.model, dyn.acceleration, h, tableau(integrator), LieChart(sm.model))
    model = sm.model
    n_steps = int(math.ceil(float(duration) / h - 1e-9))
    if n_steps > MAX_STEPS:
        raise SloshModelError(f"{sm.source}: duration={duration!r} s at dt = {h:.6g} s is {n_steps:.3g} steps "
                              f"(more than MAX_STEPS = {MAX_STEPS:.0e}, days of CPU): shorten the run")
    every = max(1, int(round(2 * math.pi / w / samples_per_spin / h)))
    spin_axis = axes.spin

    pv = dyn.pivots
    iv = np.concatenate([np.arange(i, i + 3) for i in pv.idx_v]) if pv.n else np.zeros(0, int)
    # History memory is bounded and allocated once: one row per recorded sample, never per stage
    n_rec = n_steps // every + 2
    rec = {"t": np.empty(n_rec), "nut": np.empty(n_rec), "spin": np.empty(n_rec), "e": np.empty(n_rec),
           "h": np.empty((n_rec, 3)), "p": np.empty((n_rec, 3)), "th": np.empty((n_rec, pv.n, 3)),
           "om": np.empty((n_rec, pv.n, 3)), "q": np.empty((n_rec, model.nq)), "v": np.empty((n_rec, model.nv))}
    count = 0

    def record(t, q, v):
        nonlocal count
        i = count
        p, hw = dyn.momentum(q, v)
        rot = dyn.base_rotation(q)
        rec["t"][i] = t
        rec["nut"][i] = nutation_angle(rot.T @ hw, spin_axis)
        rec["spin"][i] = v[3:6] @ spin_axis
        theta = rotation_vectors(pv, q)
        rec["e"][i] = dyn.energy(q, v, theta)
        rec["h"][i] = hw
        rec["p"][i] = p
        rec["th"][i] = theta
        rec["om"][i] = v[iv].reshape(-1, 3)
        rec["q"][i] = q
        rec["v"][i] = v
        count += 1

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=round(n_steps * h), unit="sim s", desc=f"simulate {sm.name}", leave=False)
    health = _Health(spin, h, n_steps, dt is not None, integrator)
    q, v = q0.copy(), v0.copy()
    record(0.0, q, v)
    health.sample(0, q, rec["e"][0], rec["h"][0])
    theta0 = rec["nut"][0]
    try:
        # a diverging state is reported by the health checks, not by numpy's overflow warnings
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(1, n_steps + 1):
                q_before = q
                try:
                    q, v = stepper.step(q, v)
                except (RuntimeError, ValueError, np.linalg.LinAlgError) as e:  # Pinocchio/numpy, garbage state
                    raise health.fail(k, f"the integrator step failed ({type(e).__name__}: {e})", q) from None
                health.finite(k, q, v, q_before)
                if k % every == 0 or k == n_steps:
                    record(k * h, q, v)
                    health.sample(k, q, rec["e"][count - 1], rec["h"][count - 1])
                    if bar is not None:
                        bar.update(round(k * h) - bar.n)
                    if stop_growth and theta0 > 0:
                        ratio = rec["nut"][count - 1] / theta0
                        if ratio > stop_growth or ratio < 1.0 / stop_growth:
                            break
    finally:
        if bar is not None:
            bar.close()
    cut = {key: arr[:count].copy() for key, arr in rec.items()}  # copies: the unused tail is freed
    return History(
        t=cut["t"], nutation=cut["nut"], spin_rate=cut["spin"], energy=cut["e"], momentum=cut["h"],
        linear_momentum=cut["p"], joint_angles=cut["th"], joint_rates=cut["om"], q=cut["q"], v=cut["v"],
        spin_axis=spin_axis,
        joint_names=tuple(j.name for j in sm.slosh), model=sm.name, source=sm.source, w=w, dt=h,
        integrator=integrator)
