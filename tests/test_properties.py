"""Property-based physics (issue 5): random valid spinners obey the conservation laws and the
energy-sink rule, and the two time-constant methods agree on them.

Random stacks: a core with prolate or oblate totals (slightly triaxial), carrying 1 to 4 slosh bodies
of three kinds, each with random mass, size, inertia, stiffness and damping, at a random spin rate:

* on-axis pendulums (pivot on the spin axis, arm along it) with pivot stiffness above the centrifugal
  softening, so that the pendulum stays on the axis;
* off-axis radial pendulums (pivot off the axis, arm pointing away from it): their products of inertia
  tilt the stack's principal axis, so most of these go through the relative-equilibrium search;
* spherical slugs anywhere in the stack (CM at the pivot, isotropic inertia);

and pendulum springs on the rotation vector (the default) or on x-y-z Euler angles.

Properties: zero damping -> energy and angular momentum conserved; damping -> momentum conserved and
energy non-increasing; prolate -> nutation grows, oblate -> decays; linear and simulated tau within 2%
where the growth is slow enough to fit.

Profiles: quick (the default, for CI: the whole file in well under a minute, derandomized so a failure
reproduces) and deep (``HYPOTHESIS_PROFILE=deep``: many more examples, random, with the example
database so a failure found once is replayed first).
"""
import itertools
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, note, settings
from hypothesis import strategies as st

import slosh_pin as sp
from slosh_pin import builder
from slosh_pin.equilibrium import relative_equilibrium
from slosh_pin.so3 import euler_xyz, joint_rotation
from slosh_pin.simulate import default_step
from slosh_pin.steady import SteadySpin

PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "quick")
DEEP = PROFILE == "deep"


def profile(quick: int, deep: int):
    """Per-test settings: example counts from the profile; no deadline (a simulation's time depends on
    the random model's fastest mode)."""
    return settings(max_examples=deep if DEEP else quick, deadline=None, derandomize=not DEEP,
                    database=settings.default.database if DEEP else None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
                    print_blob=True)


_DIR = Path(tempfile.mkdtemp(prefix="slosh_props_"))
_COUNT = itertools.count()

def num(lo, hi):
    """A float in [lo, hi] to 4 significant digits, as an engineer would write it (hypothesis would
    otherwise also try 1e-180, a legal number no model has)."""
    return st.floats(lo, hi).map(lambda x: 0.0 if abs(x) < 1e-6 else float(f"{x:.4g}"))


def _pendulum_inertia(axis, ia, it):
    """(3x3) inertia about the bob's CM: ia about the arm direction ``axis``, it transverse."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return tuple(map(tuple, it * np.eye(3) + (ia - it) * np.outer(a, a)))


@st.composite
def slosh_body(draw, i, w, zc, kind=None, it=None, i_spin=None):
    kind = kind or draw(st.sampled_from(["axial", "radial", "slug"]))
    joint = f"j{i}"
    mass = draw(num(2.0, 40.0))
    if kind == "flatley":
        # a big slug near the spin axis, damped within a factor 3 of Flatley's c_F = Iss Is w / IT:
        # growth or decay within minutes (tau_min = 2 IT^2 / (Iss w |IT - Is|))
        radius = draw(num(0.3, 0.6))
        i_ss = draw(num(0.002, 0.02)) * it
        mass = min(i_ss / (0.4 * radius**2), 300.0)
        i_ss = 0.4 * mass * radius**2
        c = draw(num(1 / 3, 3.0)) * i_ss * i_spin * w / it
        centre = (draw(num(-0.1, 0.1)), 0.0, zc + draw(num(-0.3, 0.3)))
        return builder.Slug(joint, f"b{i}", centre, mass, i_ss, c)
    if kind == "slug":
        radius = draw(num(0.1, 0.4))
        i_ss = 0.4 * mass * radius**2
        off = draw(st.booleans())
        r = draw(num(0.2, 0.8)) if off else 0.0
        phi = draw(num(0, 2 * math.pi))
        centre = (r * math.cos(phi), r * math.sin(phi), zc + draw(num(-0.8, 0.8)))
        c = draw(num(0.05, 1.0)) * 10 * i_ss  # damping time I_ss / c between 0.1 and 2 s
        return builder.Slug(joint, f"b{i}", centre, mass, i_ss, c)
    length = draw(num(0.05, 0.3))
    it = draw(st.sampled_from([0.0, draw(num(0.0, 0.3))]))  # often the paper's point mass
    ia = draw(num(0.02, 0.5))
    pivot_inertia = mass * length**2 + it
    # damping times (I / c) of at least 1/15 s about both the arm and across it: the fastest mode, and
    # with it the step, stays reasonable
    c = draw(num(0.05, 1.0)) * 15 * min(ia, pivot_inertia)
    if kind == "axial":
        sign = draw(st.sampled_from([-1.0, 1.0]))
        pivot = (0.0, 0.0, zc + draw(num(-1.2, 1.2)))
        arm = (0.0, 0.0, sign * length)
        # stiffness above the centrifugal softening w^2 (m L^2 + It - Ia) of a pendulum on the axis
        k = draw(num(1.5, 6.0)) * w**2 * max(pivot_inertia - ia, 0.1 * pivot_inertia)
        k_axis = draw(st.sampled_from([0.0, k]))
        stiffness, axis = (k, k, k_axis), (0, 0, 1)
    else:
        r = draw(num(0.3, 1.0))
        phi = draw(num(0, 2 * math.pi))
        radial = np.array([math.cos(phi), math.sin(phi), 0.0])
        pivot = tuple(r * radial + [0, 0, zc + draw(num(-0.6, 0.6))])
        arm = tuple(length * radial)
        k = draw(st.sampled_from([0.0, draw(num(0.0, 5.0)) * w**2 * pivot_inertia]))
        stiffness, axis = (k, k, k), radial
    return builder.Pendulum(joint, f"b{i}", pivot, arm, mass, _pendulum_inertia(axis, ia, it),
                            stiffness, (c, c, c))


@st.composite
def spinner(draw, shape=None, kinds=None, max_bodies=4):
    """(SloshModel, rpm, shape) of a random valid stack."""
    shape = shape or draw(st.sampled_from(["prolate", "oblate"]))
    rpm = draw(num(30.0, 90.0))
    w = rpm * math.pi / 30
    it1 = draw(num(1000.0, 4000.0))
    it2 = it1 * (1 + draw(num(0.0, 0.05)))
    ratio = draw(num(0.3, 0.75) if shape == "prolate" else num(1.3, 1.6))
    zc = draw(num(0.0, 1.0))
    n = draw(st.integers(1, max_bodies))
    tanks = [draw(slosh_body(i, w, zc, kinds[i % len(kinds)] if kinds else None, it1, ratio * it1))
             for i in range(n)]
    core = builder.core_for_totals("core", draw(num(500.0, 3000.0)), (0, 0, zc),
                                   (it1, it2, ratio * it1), tanks)
    path = _DIR / f"s{next(_COUNT)}.urdf"
    text = builder.write_urdf("random", core, tanks)
    if draw(st.booleans()):  # the optional x-y-z Euler-angle pivot spring instead of the rotation vector
        text = text.replace('model="pendulum"', 'model="pendulum" spring="euler_xyz"')
    path.write_text(text)
    note(path.read_text())
    try:
        sm = sp.load(path)
    except sp.SloshModelError as e:  # the core left over is not a body (tanks too big for the totals)
        note(str(e))
        assume(False)
    return sm, rpm, shape


def undamped(sm):
    return sm.with_joint_params({j.name: {"damping": 0.0} for j in sm.slosh})


def _relative_drift(h):
    e = np.abs(h.energy - h.energy[0]).max() / abs(h.energy[0])
    m = np.linalg.norm(h.momentum - h.momentum[0], axis=1).max() / np.linalg.norm(h.momentum[0])
    return e, m


def _stable(sm, rpm):
    """The linearisation, for a model whose steady spin is stable apart from the nutation mode itself.

    The generators can make slosh bodies that the spin throws over (a radial pendulum whose lumped
    moment about its arm exceeds what the centrifugal field restores, a weak spring): a slosh mode with
    Re(lambda) > 0 then swings the body far within seconds. Those are physics, not test subjects here
    (the health checks stop such runs once the step no longer resolves them)."""
    try:
        lin = sp.linearize(sm, rpm)
    except sp.SloshModelError as e:  # e.g. no equilibrium near the neutral pose
        note(str(e))
        assume(False)
    lam = lin.eigenvalues
    pair = [lin.mode, int(np.argmin(np.abs(lam - np.conj(lam[lin.mode]))))]
    others = np.delete(lam, pair)
    note(f"tau {lin.tau_s:.6g} s; fastest slosh growth {others.real.max():.3g} 1/s")
    assume(others.real.max() < 1e-6 * lin.w)
    return lin, others


def _affordable(sm, rpm):
    """Stable, and not so stiff that a 20 s run would take seconds."""
    lin, others = _stable(sm, rpm)
    assume(lin.fastest_rate < 120.0)
    return lin, others


def _near_spring_singularity(sm, h) -> bool:
    """Did a sprung joint come near its spring law's singular set during the run? (The rotation
    vector's cut at 180 deg, passed or approached; the Euler law's gimbal lock at b = 90 deg or its
    wraps at 180 deg.)"""
    for i, j in enumerate(sm.slosh):
        if not max(j.stiffness) > 0:
            continue
        th = h.joint_angles[:, i]
        ang = np.linalg.norm(th, axis=1)
        flips = (np.einsum("tk,tk->t", th[1:], th[:-1]) < 0) & (np.minimum(ang[1:], ang[:-1]) > math.pi / 2)
        if ang.max() > 0.9 * math.pi or flips.any():
            return True
        if j.spring == "euler_xyz":
            e = np.array([euler_xyz(joint_rotation(q, j.idx_q)) for q in h.q])
            if np.abs(e[:, 1]).max() > 0.75 * math.pi / 2 or np.abs(e[:, [0, 2]]).max() > 0.9 * math.pi:
                return True
    return False


def _run(sm, rpm):
    """20 s from 3 deg of nutation, within the regime the properties are about.

    Two kinds of run are set aside, both found by this file's deep profile and both the business of the
    health checks (tests/test_health.py), not conservation failures:

    * a sprung joint near its spring law's singular set: the rotation vector's cut at 180 deg (a
      pendulum with no swirl stiffness, undamped, swirls freely through it; the torque jumps there and
      the energy with it, 3e-7 of E per crossing whatever the step), or the Euler law's gimbal lock
      (the spring torque grows as 1 / cos b and the motion outruns any step sized on the
      linearisation);
    * a transient too violent for the default step (the step is sized on the linearisation about steady
      spin; a light stack thrown 100 deg by 3 deg of nutation is not that): the health checks stop the
      run, and the property is then checked at a 16x smaller step.
    """
    for refine in (1, 16):
        dt = None if refine == 1 else default_step(SteadySpin(sm, w=rpm * math.pi / 30)) / refine
        try:
            h = sp.simulate(sm, rpm, nutation_deg=3.0, duration=20.0, stop_growth=None, dt=dt)
            break
        except sp.SloshModelError as e:
            note(str(e))
            assume("180 deg" not in str(e) and "gimbal lock" not in str(e))  # the spring's singular set
            if refine > 1:
                raise
            event("default step stopped by the health checks; checked at dt / 16")
    assume(not _near_spring_singularity(sm, h))
    return h


def _violations(h, damped: bool) -> dict:
    """How far a run is from the conservation laws (relative): energy (undamped) or its largest rise
    between samples (damped), angular momentum, linear momentum."""
    e, m = _relative_drift(h)
    out = {"momentum": m, "linear momentum": np.abs(h.linear_momentum).max() / np.linalg.norm(h.momentum[0])}
    if damped:
        out["energy rise"] = max(0.0, float(np.diff(h.energy).max() / h.energy[0]))
    else:
        out["energy"] = e
    return out


#: Conservation to 1e-9 over the 20 s run (energy rises between samples: 1e-12 of E) at the default step.
LIMITS = {"energy": 1e-9, "momentum": 1e-9, "linear momentum": 1e-9, "energy rise": 1e-12}


def _assert_conserved(sm, rpm, h, damped: bool):
    """The laws hold to LIMITS at the default step; where they do not, the excess must be integration
    error, which RK8 shrinks ~4^8-fold at a quarter of the step (at least 100-fold, or below LIMITS).

    (The default step is sized on the linearisation about steady spin; the deep profile found stacks
    whose transient outruns it: a free swirl spun up to 10 rad/s on 0.02 kg m^2 about the arm, momentum
    drift 1.2e-10 at the default step and 5e-13 at half of it.)"""
    v = _violations(h, damped)
    note(f"default step: {v}")
    over = {k: x for k, x in v.items() if x > LIMITS[k]}
    if not over:
        return
    event("default step above the limits: checked convergence at dt / 4")
    h4 = sp.simulate(sm, rpm, nutation_deg=3.0, duration=20.0, stop_growth=None,
                     dt=default_step(SteadySpin(sm, w=rpm * math.pi / 30)) / 4)
    v4 = _violations(h4, damped)
    note(f"dt / 4: {v4}")
    for k, x in over.items():
        assert v4[k] <= LIMITS[k] or v4[k] < x / 100, (k, x, v4[k])


@profile(quick=15, deep=150)
@given(spinner())
def test_zero_damping_conserves_energy_and_momentum(case):
    sm, rpm, _ = case
    sm = undamped(sm)
    _affordable(sm, rpm)
    _assert_conserved(sm, rpm, _run(sm, rpm), damped=False)


@profile(quick=15, deep=150)
@given(spinner())
def test_damping_conserves_momentum_and_dissipates_energy(case):
    sm, rpm, _ = case
    _affordable(sm, rpm)
    h = _run(sm, rpm)
    _assert_conserved(sm, rpm, h, damped=True)
    assert h.energy[-1] < h.energy[0]


@profile(quick=100, deep=2000)
@given(spinner())
def test_prolate_grows_oblate_decays(case):
    """The energy-sink rule: dissipation destabilises spin about the minor axis and stabilises spin
    about the major one."""
    sm, rpm, shape = case
    lin, _ = _stable(sm, rpm)
    ax = relative_equilibrium(sm, w=lin.w).axes
    assert ax.prolate if shape == "prolate" else ax.oblate
    note(f"participation {lin.participation:.4f}")
    assert lin.participation > 0.5
    assert (lin.tau_s > 0) if shape == "prolate" else (lin.tau_s < 0)


@profile(quick=10, deep=100)
@given(spinner(kinds=["flatley", "axial", "radial", "slug"]))
def test_linear_and_simulated_tau_agree(case):
    """Where the growth is slow enough to fit (and fast enough to afford): 30 s <= |tau| <= 600 s, the
    slosh transients gone within 3% of the run, a clean nutation mode. The run lasts |tau| (between 60
    and 200 s): enough e-folding for the fit, little enough for CI; 0.1 deg initial nutation."""
    sm, rpm, _ = case
    lin, others = _affordable(sm, rpm)
    tau = lin.tau_s
    assume(30.0 <= abs(tau) <= 600.0 and lin.participation > 0.9)
    duration = min(max(abs(tau), 60.0), 200.0)
    decaying = others[others.real < -1e-6]
    assume(len(decaying) == 0 or 1.0 / np.abs(decaying.real).min() < 0.03 * duration)
    # the run's cost: steps = duration max(|lambda|max, w) / STEP_FACTOR (< ~4 s of CPU)
    assume(duration * max(lin.fastest_rate, lin.w) / 0.4 < 8000)
    # 0.1 deg: the linearisation is the small-amplitude limit, and a lightly damped pendulum near
    # resonance with the nutation swings far enough at 1 deg to shift the fitted tau by a few % (found
    # by this test: -45.52 s linear, -47.06 s at 1 deg, -45.53 s at 0.1 deg)
    sim = sp.time_constant(sm, rpm, "simulate", duration=duration, nutation_deg=0.1)
    note(f"linear {tau:.6g} s, simulate {sim.tau_s:.6g} s over {duration:.3g} s")
    assert sim.tau_s == pytest.approx(tau, rel=0.02)
