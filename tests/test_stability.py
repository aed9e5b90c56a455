"""A slosh body that tips over: centrifugal softening beats the pivot spring (docs/stability.md).

An on-axis pendulum tilted by theta moves mass off the spin axis; at fixed spin w the effective potential
V_w = 1/2 k theta^2 - 1/2 w^2 I_spin(theta) then curves down once k < k_c = w^2 B, with (derived here
by hand, second order in theta, from the paper's numbers: no Pinocchio)

    B = m L^2 (1 - m/M) + I_t - I_s - (m L_z z_b + I_t - I_s)^2 / (I_T - I_S)

(m, L_z, z_b: bob mass, its arm and height above the stack's CM; I_t, I_s: its own moments; I_T, I_S:
the stack's). Below k_c the neutral pose is a maximum of V_w, the damped pendulum falls off it to a ring
of off-axis poses, and steady spin is linearised about one of those.
"""
import math

import numpy as np
import pinocchio as pin
import pytest

import slosh_pin as sp
from slosh_pin import linear, stacks
from slosh_pin.builder import Pendulum, core_for_totals, write_urdf
from slosh_pin.equilibrium import escape_saddle, potential_curvature, relative_equilibrium
from slosh_pin.spin import stack_axes, steady_spin_velocity

W = 2 * math.pi


def critical_stiffness(w: float) -> float:
    """k_c (N m/rad) of the literal Triana pendulum (module doc), from the paper's numbers."""
    m, a_z = stacks.TRIANA_M2, -stacks.TRIANA_L2
    i_t, i_s = 0.0, stacks.TRIANA_IO / stacks.TRIANA_PROPELLANT * m
    z_b = stacks.TRIANA_TANK_Z - stacks.TRIANA_H1 - stacks.TRIANA_CM_Z + a_z
    big_t, big_s = stacks.TRIANA_IT, stacks.TRIANA_ISPIN
    b = (m * a_z**2 * (1 - m / stacks.TRIANA_MASS) + i_t - i_s
         - (m * a_z * z_b + i_t - i_s) ** 2 / (big_t - big_s))
    return w * w * b


def with_k(sm, k):
    return sm.with_params(tank_pivot_stiffness=(k, k, 0.0))


def test_critical_stiffness_closed_form(triana_pendulum):
    """Just above k_c the on-axis pose is kept; just below, the pendulum tips, by an angle growing as
    sqrt(k_c - k) (a pitchfork). k_c = 9.878 N m/rad at 60 rpm, 61.74 at 150 rpm (above the nominal 54.74)."""
    k_c = critical_stiffness(W)
    assert k_c == pytest.approx(9.8779, abs=1e-3)
    # the engine's curvature of V_w (finite differences of Pinocchio's RNEA) with the tilt spring off
    curv = potential_curvature(with_k(triana_pendulum, 0.0), w=W)
    assert curv[:2] == pytest.approx([-k_c, -k_c], rel=1e-6) and abs(curv[2]) < 1e-6 * k_c
    above = with_k(triana_pendulum, k_c * 1.001)
    assert escape_saddle(above, relative_equilibrium(above, w=W)) == []
    lin = sp.linearize(above, 60)
    assert not lin.equilibrium.deflected and lin.unstable_modes.size == 0
    angles = []
    for frac in (0.01, 0.04):
        below = with_k(triana_pendulum, k_c * (1 - frac))
        lin = sp.linearize(below, 60)
        assert lin.equilibrium.deflected and lin.unstable_modes.size == 0
        angles.append(math.radians(float(lin.equilibrium.deflection_deg[0])))
    assert angles[0] < 0.15 and angles[1] / angles[0] == pytest.approx(2.0, rel=0.02)
    # the same law at 150 rpm: the nominal spring is too weak there
    assert critical_stiffness(2.5 * W) == pytest.approx(6.25 * k_c, rel=1e-12) and 6.25 * k_c > 54.74
    assert sp.linearize(triana_pendulum, 150).equilibrium.deflected


def test_tipped_pendulum_settles_where_escape_says(triana_pendulum):
    """From the on-axis pose (k = 5 < k_c) with a 1e-3 rad/s nudge, the simulated pendulum swings out and
    settles at the relative equilibrium of the spin rate it ends with (the swing-out raises I_spin, and
    the momentum is conserved, so the spin slows): angle to 0.005 deg, |H| = I_spin w to 1e-4."""
    sm = with_k(triana_pendulum, 5.0)
    q0 = pin.neutral(sm.model)
    v0 = steady_spin_velocity(sm, stack_axes(sm), w=W)
    v0[6] += 1e-3
    h = sp.simulate(sm, 60, duration=150.0, q0=q0, v0=v0, stop_growth=None)
    late = h.t > 100.0
    angle = np.degrees(np.linalg.norm(h.joint_angles[late, 0], axis=1))
    w_end = float(h.spin_rate[late].mean())
    assert w_end < W * (1 - 1e-4)
    eq = escape_saddle(sm, relative_equilibrium(sm, w=w_end))[0]
    assert eq.deflection_deg[0] == pytest.approx(53.64, abs=0.01)
    assert angle.mean() == pytest.approx(eq.deflection_deg[0], abs=0.005)
    assert np.linalg.norm(h.momentum[-1]) == pytest.approx(eq.axes.i_spin * w_end, rel=1e-4)


@pytest.mark.parametrize("k", [5.0, 1.0])
def test_linear_equals_simulate_about_the_tipped_pose(triana_pendulum, k):
    """Both methods about the off-axis equilibrium: simulate (0.1 deg nutation, 300 s) equals linear to
    1e-4 (measured 1.3e-5 and 1.9e-5)."""
    sm = with_k(triana_pendulum, k)
    lin = sp.time_constant(sm, 60, "linear")
    assert lin.detail.equilibrium.deflected
    sim = sp.time_constant(sm, 60, "simulate", nutation_deg=0.1, duration=300.0)
    assert sim.tau_s == pytest.approx(lin.tau_s, rel=1e-4)


def test_growing_slosh_mode_is_refused(triana_pendulum, monkeypatch):
    """When a slosh mode grows and there is no lower equilibrium to fall into (here: the search is made
    to find none), there is no nutation time constant: a clear error from both methods, not a number."""
    sm = with_k(triana_pendulum, 5.0)
    monkeypatch.setattr(linear, "escape_saddle", lambda *a: [])
    for method in ("linear", "simulate"):
        with pytest.raises(sp.SloshModelError) as e:
            sp.time_constant(sm, 60, method, duration=10.0)
        msg = str(e.value)
        assert "unstable in a slosh mode" in msg and "mostly joint 'tank_pivot'" in msg
        assert "eigenvalue 0.4773+0.5014j" in msg and "no nutation time constant" in msg
    lin = linear.linearize(sm, w=W, refuse_unstable=False)
    assert lin.unstable_modes.size == 2  # the tipping mode and its conjugate


def test_lightly_damped_pendulum_still_tips(triana_pendulum):
    """c = 1e-5 N m s/rad: the pendulum tips slowly (Re 2.4e-6 1/s), but 25x faster than the nutation
    grows: the threshold follows the nutation's own growth, so it is not passed off as stable
    (independent review)."""
    sm = triana_pendulum.with_params(tank_pivot_stiffness=(5.0, 5.0, 0.0), tank_pivot_damping=1e-5)
    lin = sp.linearize(sm, 60)
    assert lin.equilibrium.deflection_deg[0] == pytest.approx(53.66, abs=0.01)
    assert lin.unstable_modes.size == 0 and lin.tau_s > 1e6


def _urdf(tmp_path, name, tanks):
    core = core_for_totals("core", stacks.TRIANA_MASS, (0, 0, stacks.TRIANA_CM_Z),
                           (stacks.TRIANA_IT, stacks.TRIANA_IT, stacks.TRIANA_ISPIN), tanks)
    path = tmp_path / f"{name}.urdf"
    path.write_text(write_urdf(name, core, tanks))
    return sp.load(path)


def test_tipping_to_nowhere(tmp_path):
    """Four soft radial pendulums pointing inward tip over to the spring's 180 deg cut: no time constant
    (clear error naming the body), but refuse_unstable=False returns the linearisation with its growing
    modes, and simulate still runs (independent review)."""
    tanks = [Pendulum(f"p{i}", f"l{i}", (0.6 * math.cos(a), 0.6 * math.sin(a), stacks.TRIANA_CM_Z),
                      (-0.1 * math.cos(a), -0.1 * math.sin(a), 0.0), 20.0, (0.01,) * 3, (5.0, 5.0, 0.0),
                      (4.569,) * 3) for i, a in enumerate(np.arange(4) * math.pi / 2)]
    sm = _urdf(tmp_path, "inward", tanks)
    with pytest.raises(sp.SloshModelError, match="tips over from its steady-spin pose"):
        sp.time_constant(sm, 60)
    lin = sp.linearize(sm, 60, refuse_unstable=False)
    assert lin.unstable_modes.size > 0 and not lin.equilibrium.deflected
    h = sp.simulate(sm, 60, duration=2.0, stop_growth=None)
    assert np.abs(h.joint_angles).max() > 0.05  # on its way out


def test_mirror_poses_give_the_worst_case(tmp_path):
    """An on-axis soft pendulum beside a radial one tips to either of two mirror poses, equally low in
    V_w, that the spin sense tells apart: linearize reports the shorter time constant (independent
    review: 208.6 vs 203.4 s)."""
    z = stacks.TRIANA_TANK_Z - stacks.TRIANA_H1
    tanks = [Pendulum("axial", "bob", (0, 0, z), (0, 0, -stacks.TRIANA_L2), 49.44, (0.01, 0.01, 0.35),
                      (5.0, 5.0, 0.0), (4.569,) * 3),
             Pendulum("radial", "side", (0.8, 0, stacks.TRIANA_CM_Z), (0.3, 0, 0), 60.0, (0.01, 0.01, 0.35),
                      (3.0, 3.0, 0.0), (4.569,) * 3)]
    sm = _urdf(tmp_path, "mirror", tanks)
    eq = relative_equilibrium(sm, w=W)
    poses = escape_saddle(sm, eq)
    assert len(poses) == 2
    taus = sorted(linear.linearize_at(sm, p, sp.dynamics.Dynamics(sm)).tau_s for p in poses)
    assert taus[1] / taus[0] > 1.01  # the two really differ
    assert sp.linearize(sm, 60).tau_s == pytest.approx(taus[0], rel=1e-8)


def test_tipping_with_a_near_zero_spin_inertia(tmp_path):
    """Pendulum spin inertia 1e-9 kg m^2: the tipped pose is found whatever the last bit of w (the
    balance is judged by the pivot torques, not only by accelerations that a 1e-9 inertia blows up;
    independent review: 60 rpm failed where 2 pi rad/s passed), and at the same angle for both."""
    path = tmp_path / "tiny_spin.urdf"
    path.write_text(stacks.triana_pendulum(pendulum_spin=1e-9))
    sm = with_k(sp.load(path), 5.0)
    a, b = sp.linearize(sm, 60), linear.linearize(sm, w=W)
    assert a.equilibrium.deflection_deg[0] == pytest.approx(73.42, abs=0.01)
    assert a.equilibrium.deflection_deg[0] == pytest.approx(b.equilibrium.deflection_deg[0], abs=1e-6)
    assert a.tau_s == pytest.approx(b.tau_s, rel=1e-6)


def test_tipping_of_a_tiny_pendulum(tmp_path):
    """A pendulum scaled down (mass, inertia, damping by f; spring at half its own k_c) tips by an angle
    that tends to a limit as f -> 0 (its pull on the stack vanishes): 54.302 deg for f = 2e-5, 6e-6 and
    2e-8 alike. The descent judges balance by the body's own torque scale (independent review: a
    stack-sized tolerance stopped a 3e-4 kg pendulum at 6e-8 deg)."""
    z = stacks.TRIANA_TANK_Z - stacks.TRIANA_H1
    angles = []
    for m in (1e-3, 3e-4, 1e-6):
        f = m / 49.44
        tanks = [Pendulum("axial", "bob", (0, 0, z), (0, 0, -stacks.TRIANA_L2), m, (0.01 * f, 0.01 * f, 0.35 * f),
                          (5.0, 5.0, 0.0), (4.569 * f,) * 3)]
        sm = _urdf(tmp_path, f"tiny{len(angles)}", tanks)
        k_c = -potential_curvature(sm.with_params(axial_stiffness=(0.0, 0.0, 0.0)), w=W).min()
        lin = sp.linearize(sm.with_params(axial_stiffness=(k_c / 2, k_c / 2, 0.0)), 60)
        angles.append(float(lin.equilibrium.deflection_deg[0]))
    assert angles == pytest.approx([54.3019] * 3, abs=1e-3)


def test_tipping_beside_a_very_stiff_mode(tmp_path):
    """Pendulum spin inertia 1e-12 kg m^2 makes a swirl mode of |lambda| = c / I ~ 5e12 1/s; a rounding
    tolerance scaled by it (4.6 1/s) would hide the tipping mode (0.58 1/s) and return the on-axis tau
    (404 s). Each eigenvalue's own error bound does not: the tipped answer of 1e-9 and 1e-6 inertia
    (506.27 s, 45.27 deg at k = 15; independent review)."""
    taus = []
    for spin in (1e-6, 1e-12):
        path = tmp_path / f"spin{spin:g}.urdf"
        path.write_text(stacks.triana_pendulum(pendulum_spin=spin))
        lin = sp.linearize(with_k(sp.load(path), 15.0), 60)
        assert lin.fastest_rate > 1e6 and lin.equilibrium.deflection_deg[0] == pytest.approx(45.27, abs=0.01)
        taus.append(lin.tau_s)
    assert taus[1] == pytest.approx(taus[0], rel=1e-4)


def test_readme_tipping_numbers(triana_pendulum):
    """docs/stability.md's other tipping numbers: k_c = 27.44 N m/rad at 100 rpm (engine = closed form); the
    pendulum with no tilt spring swings out to 89.79 deg (a 1-DOF minimisation of V_w by the independent
    reviewer: 89.788); tipping at k = 5 raises I_spin by 2.8e-4, the spin-rate shift of a conserved H."""
    w100 = 100 * 2 * math.pi / 60
    assert critical_stiffness(w100) == pytest.approx(27.44, abs=0.01)
    curv = potential_curvature(with_k(triana_pendulum, 0.0), w=w100)
    assert curv[0] == pytest.approx(-critical_stiffness(w100), rel=1e-6)
    free = sp.linearize(with_k(triana_pendulum, 0.0), 60).equilibrium
    assert free.deflection_deg[0] == pytest.approx(89.788, abs=0.005)
    sm = with_k(triana_pendulum, 5.0)
    tipped = sp.linearize(sm, 60).equilibrium
    assert tipped.axes.i_spin / stack_axes(sm).i_spin - 1 == pytest.approx(2.8e-4, abs=0.05e-4)


def _two_tipping_pendulums(tmp_path) -> sp.SloshModel:
    """Two inverted pendulums on the spin axis (arms along +z), both springs below their k_c at 30 rpm
    (0.86 and 0.97 of it), Euler-angle springs: both tip. A review's generated stack (tip.py case 223)."""
    tanks = [Pendulum("p0", "bob0", (0, 0, 0.4947), (0, 0, 0.0638), 4.536, (0.001706,) * 3,
                      (0.15744, 0.18953, 0.15744), (0.00246,) * 3),
             Pendulum("p1", "bob1", (0, 0, 1.0583), (0, 0, 0.2569), 31.53, (0.12457,) * 3,
                      (19.836, 18.691, 19.836), (1.206,) * 3)]
    core = core_for_totals("core", 1500.0, (0, 0, 0.6), (1100.0, 1050.0, 400.0), tanks)
    path = tmp_path / "two_tip.urdf"
    path.write_text(write_urdf("two_tip", core, tanks).replace("<slosh joint=", '<slosh spring="euler_xyz" joint='))
    return sp.load(path)


def test_a_fall_that_ends_on_a_saddle_falls_on(tmp_path):
    """The first fall from the neutral pose stops on a saddle of V_w, the pendulums partly tipped (a
    slosh mode still grows there, 0.17 1/s; this used to be refused); the fall is repeated from it
    (linear.ESCAPE_ROUNDS) to a minimum of V_w. The full simulation agrees
    twice. Started a hair off the neutral pose, its damped pendulums settle at the equilibrium's angles
    for the spin rate they end at (the tipped stack's larger spin inertia slows it, 3.14159 -> 3.14044
    rad/s at constant momentum: 25.909 and 15.593 deg against 25.971 and 15.709 at 30 rpm). Started at
    the equilibrium, it gives the linear time constant."""
    sm = _two_tipping_pendulums(tmp_path)
    w = math.pi  # 30 rpm
    first = escape_saddle(sm, relative_equilibrium(sm, w=w))
    assert linear.linearize_at(sm, first[0], sp.dynamics.Dynamics(sm)).unstable_modes.size  # a saddle
    lin = sp.linearize(sm, 30)
    assert not lin.unstable_modes.size
    assert potential_curvature(sm, w=w, q=lin.equilibrium.q).min() > -1e-9
    assert min(lin.equilibrium.deflection_deg) > 10  # both have tipped
    q0 = pin.neutral(sm.model)
    v0 = steady_spin_velocity(sm, stack_axes(sm), w=w)
    v0[6:] += 1e-3  # rad/s on every joint axis: off the unstable neutral pose
    h = sp.simulate(sm, 30, duration=600.0, q0=q0, v0=v0, stop_growth=None, samples_per_spin=2)
    settled = np.degrees(np.linalg.norm(h.joint_angles[-100:], axis=2)).mean(axis=0)
    w_end = float(np.mean(h.spin_rate[-100:]))
    assert w_end < w - 1e-4
    there = linear.linearize(sm, w=w_end).equilibrium.deflection_deg
    assert settled == pytest.approx(there, abs=0.02)
    sim = sp.time_constant(sm, 30, "simulate")
    assert sim.tau_s == pytest.approx(lin.tau_s, abs=2 * sim.tau_err_s) and not sim.warning
