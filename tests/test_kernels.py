"""The optional C kernels (slosh_pin/_kernels.c) against the plain-float Python path they replace:
the same arithmetic, so the same bits, joint by joint and over a whole run."""
import math

import numpy as np
import pinocchio as pin
import pytest

import slosh_pin as sp
from slosh_pin import expint, integrate, kernels, pivot
from slosh_pin.pivot import UNSPRUNG, joint_torque3, pivots_of
from slosh_pin.so3 import jr_inv_apply3

needs_c = pytest.mark.skipif(not kernels.COMPILED, reason="the C kernels were not built (no compiler at install)")


def _quaternions(rng, n):
    """Unit quaternions (x, y, z, w) from tiny (the series branches) through large rotations, both signs of w."""
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([10.0 ** rng.uniform(-12, -3, n // 3), rng.uniform(0, 3.1, n - n // 3)])
    quats = np.column_stack([axes * np.sin(angles / 2)[:, None], np.cos(angles / 2)])
    quats[::4] *= -1  # -q: the same rotation
    return quats * rng.uniform(0.999, 1.001, (n, 1))  # not exactly unit: the kernels normalise as Python does


@needs_c
def test_joint_torque_bit_equal_to_python():
    rng = np.random.default_rng(3)
    quats = _quaternions(rng, 300)
    for quat in quats:
        rate = rng.normal(size=3)
        k = tuple(rng.uniform(0, 100, 3)) if rng.random() < 0.8 else UNSPRUNG
        c = tuple(rng.uniform(0, 50, 3))
        q = np.concatenate([[0, 0, 0, 0, 0, 0, 1.0], quat])
        v = np.concatenate([rng.normal(size=6), rate])
        table = np.array([[7, 6, *k, *c, 0.0 if k == UNSPRUNG else 1.0]])
        out = np.zeros(9)
        kernels.native.pivot_torque(q, v, table, out)
        want = ((-c[0] * rate[0], -c[1] * rate[1], -c[2] * rate[2]) if k == UNSPRUNG
                else joint_torque3(*quat, *rate, *k, *c))
        assert out[6:].tolist() == list(want)
        assert not out[:6].any()


@needs_c
def test_lie_chart_rows_bit_equal_to_python():
    rng = np.random.default_rng(4)
    u = np.concatenate([rng.normal(size=30) * 10.0 ** rng.uniform(-9, 0.4, 30)])
    v = rng.normal(size=30)
    out = np.empty(30)
    kernels.native.jr_inv_rows(u, v, out)
    want = [x for i in range(0, 30, 3) for x in jr_inv_apply3(*u[i:i + 3], *v[i:i + 3])]
    assert out.tolist() == want


@needs_c
def test_kernels_refuse_bad_arguments_cleanly():
    out = np.zeros(9)
    with pytest.raises(ValueError, match="out of range"):
        kernels.native.pivot_torque(np.zeros(10), np.zeros(9), np.array([[7, 6, 1, 1, 1, 1, 1, 1, 1.0]]), out)
    with pytest.raises(TypeError, match="float64"):
        kernels.native.jr_inv_rows(np.zeros(3, np.float32), np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="multiple of 3"):
        kernels.native.jr_inv_rows(np.zeros(4), np.zeros(4), np.zeros(4))


@needs_c
def test_a_run_is_the_same_with_or_without_the_kernels(monkeypatch, triana_pendulum, tmp_path):
    """A fixed-step rk8 run (the chart and the torques at every stage): identical with the C kernels and
    with the Python path. A whole default time constant (etd4, whose stage is the C Remainder, which
    sums in another order than BLAS): the same samples, the states to rounding, tau within a hundredth
    of its error bar. The error bar itself is only an estimate, and its discrete choices (the tone,
    the blocks) can flip at rounding: an independent review measured it moving by up to 12% between
    the two paths on 50 random stacks (tau by at most 2.9e-6), as a 2e-16 nudge of the Python path's
    right-hand side moves it; so it is held to 25% here."""
    with_c = sp.time_constant(triana_pendulum, 60.0, "simulate")
    run_c = sp.simulate(triana_pendulum, 60.0, nutation_deg=1.0, duration=20.0)
    monkeypatch.setattr(pivot, "native", None)
    monkeypatch.setattr(integrate, "native", None)
    monkeypatch.setattr(expint, "native", None)
    without = sp.time_constant(triana_pendulum, 60.0, "simulate")
    run_py = sp.simulate(triana_pendulum, 60.0, nutation_deg=1.0, duration=20.0)
    assert abs(with_c.tau_s - without.tau_s) <= 0.01 * without.tau_err_s
    assert with_c.tau_err_s == pytest.approx(without.tau_err_s, rel=0.25)
    hc, hp = with_c.detail[1], without.detail[1]
    np.testing.assert_array_equal(hc.t, hp.t)
    np.testing.assert_allclose(hc.q, hp.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(hc.v, hp.v, rtol=0, atol=1e-12 * np.abs(hp.v).max())
    np.testing.assert_array_equal(run_c.q, run_py.q)
    np.testing.assert_array_equal(run_c.v, run_py.v)
    assert math.isfinite(with_c.tau_s)


def test_noncontiguous_arguments_take_the_python_path(triana_pendulum):
    pv = pivots_of(triana_pendulum)
    rng = np.random.default_rng(5)
    model = triana_pendulum.model
    q = pin.integrate(model, pin.neutral(model), rng.normal(size=model.nv))  # the joint swung ~1 rad
    v = rng.normal(size=model.nv)
    wide = np.zeros(2 * model.nv)
    wide[::2] = v  # a strided view: not C-contiguous
    a = pivot.pivot_torque(pv, q, v, model.nv)
    b = pivot.pivot_torque(pv, q, wide[::2], model.nv)
    assert a.tolist() == b.tolist()


@needs_c
def test_kernels_raise_what_python_raises_on_a_diverged_state():
    """Where a diverged state makes the Python path raise (a zero quaternion: ZeroDivisionError; an
    infinite rotation: math.cos's ValueError), the kernels raise the same, so a failing run reports the
    same "integrator step failed" (an independent review found NaN states reported instead)."""
    table = np.array([[7, 6, 5.0, 5.0, 5.0, 1.0, 1.0, 1.0, 1.0]])
    v = np.zeros(9)
    for quat, error in (([0.0, 0.0, 0.0, 0.0], ZeroDivisionError),):
        q = np.concatenate([[0, 0, 0, 0, 0, 0, 1.0], quat])
        with pytest.raises(error) as python:
            joint_torque3(*quat, 0.0, 0.0, 0.0, 5.0, 5.0, 5.0, 1.0, 1.0, 1.0)
        with pytest.raises(error) as native:
            kernels.native.pivot_torque(q, v, table, np.zeros(9))
        assert str(native.value) == str(python.value)
    u, rate = np.array([np.inf, 0.0, 0.0]), np.ones(3)
    with pytest.raises(ValueError) as python:
        jr_inv_apply3(*u, *rate)
    with pytest.raises(ValueError) as native:
        kernels.native.jr_inv_rows(u, rate, np.empty(3))
    assert str(native.value) == str(python.value) == "math domain error"
    u = np.array([np.nan, 1.0, 0.0])  # NaN: no error on either path, NaN out
    out = np.empty(3)
    kernels.native.jr_inv_rows(u, rate, out)
    assert np.isnan(out).all() == np.isnan(jr_inv_apply3(*u, *rate)).all()


@needs_c
def test_dynamics_binds_the_kernel_bit_equal_and_pickles(triana_pendulum):
    """Dynamics calls the C kernel itself (no pivot_torque dispatch per stage): the same bits as the
    dispatching method, on contiguous and strided states (the fallback), and after a pickle round trip
    (studies send models to worker processes)."""
    import pickle
    from slosh_pin.dynamics import Dynamics
    dyn = Dynamics(triana_pendulum)
    assert "acceleration" in vars(dyn)  # the bound kernel path, not the method
    rng = np.random.default_rng(5)
    for quat in _quaternions(rng, 40):
        q = np.concatenate([[0.1, -0.2, 0.3], pin.Quaternion(rng.normal(size=4)).normalized().coeffs(), quat])
        v = rng.normal(size=2 * dyn.model.nv)[::2]  # strided: the kernel refuses it, the Python path runs
        want = Dynamics.acceleration(dyn, q, v.copy())
        assert np.array_equal(dyn.acceleration(q, v.copy()), want)
        assert np.array_equal(dyn.acceleration(q, v), want)
    again = pickle.loads(pickle.dumps(dyn))
    assert np.array_equal(again.acceleration(q, v.copy()), want)


@needs_c
def test_etd4_binds_the_chart_kernel_bit_equal(triana_pendulum, monkeypatch):
    """ETD4 calls the joints' chart kernel itself (LieChart.joints_kernel): its stages are the same bits
    as an ETD4 made with the kernels off (LieChart.joints' Python path), from states 1e-6 to 1 rad off
    steady spin."""
    from slosh_pin.expint import ETD4, deviation_matrix
    lin = sp.linearize(triana_pendulum, 60.0)
    eq = lin.equilibrium
    model = triana_pendulum.model

    def make():
        from slosh_pin.dynamics import Dynamics
        return ETD4(model, Dynamics(triana_pendulum).acceleration, eq.q, eq.v, deviation_matrix(lin.a, eq.v[:6]))
    fast = make()
    assert fast._joints is kernels.native.jr_inv_rows
    monkeypatch.setattr(pivot, "native", None)
    monkeypatch.setattr(integrate, "native", None)
    slow = make()
    assert slow._joints == slow.chart.joints
    rng = np.random.default_rng(11)
    for scale in (1e-6, 1e-3, 1.0):
        z = scale * rng.normal(size=2 * model.nv)
        assert np.array_equal(fast.remainder(z), slow.remainder(z))


def _mixed_stack(tmp_path):
    """Three pendulums (one off-axis, sprung unequally, one heavily damped) and an off-centre slug on a
    core with products of inertia: every branch of the Remainder's torques and chart."""
    from slosh_pin import builder
    tanks = [builder.Pendulum("p0", "b0", (0.3, 0.0, 0.4), (0.0, 0.0, -0.2), 20.0, (0.2, 0.2, 0.05),
                              (40.0, 60.0, 10.0), (2.0, 3.0, 1.0)),
             builder.Pendulum("p1", "b1", (-0.2, 0.25, 0.1), (0.05, 0.0, -0.3), 15.0, (0.1, 0.15, 0.04),
                              (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)),
             builder.Pendulum("p2", "b2", (0.0, -0.3, -0.2), (0.0, 0.0, -0.1), 2.0, (0.05, 0.05, 0.05),
                              (5.0, 5.0, 5.0), (60.0, 60.0, 60.0)),
             builder.Slug("s0", "slug", (0.1, 0.1, 0.6), 30.0, 0.8, 4.0)]
    core = builder.RigidPart("core", 900.0, (0.0, 0.0, 0.0), ((400.0, 12.0, -8.0), (12.0, 380.0, 5.0),
                                                              (-8.0, 5.0, 250.0)))
    path = tmp_path / "mixed.urdf"
    path.write_text(builder.write_urdf("mixed", core, tanks))
    return sp.load(path)


def _ring(tmp_path, n):
    """n equal pendulums round the spin axis (the C stage serves any count; the other kernels stop at
    VECTORISE_FROM joints, where Dynamics takes numpy's vectorised torques)."""
    from slosh_pin import builder
    tanks = [builder.Pendulum(f"p{i}", f"b{i}", (0.4 * math.cos(2 * math.pi * i / n), 0.4 * math.sin(2 * math.pi * i / n),
                                                 0.2), (0.0, 0.0, -0.15), 8.0, (0.05, 0.05, 0.02), (30.0, 30.0, 5.0),
                              (1.5, 1.5, 1.5)) for i in range(n)]
    path = tmp_path / f"ring{n}.urdf"
    path.write_text(builder.write_urdf(f"ring{n}", builder.RigidPart("core", 800.0, (0, 0, 0), (420.0, 400.0, 300.0)),
                                       tanks))
    return sp.load(path)


def _etd(sm, rpm=55.0):
    from slosh_pin.dynamics import Dynamics
    from slosh_pin.expint import ETD4, deviation_matrix
    lin = sp.linearize(sm, rpm)
    eq = lin.equilibrium
    dyn = Dynamics(sm)
    return ETD4(sm.model, dyn.acceleration, eq.q, eq.v, deviation_matrix(lin.a, eq.v[:6]), dynamics=dyn)


@needs_c
def test_etd4_stage_kernel_agrees_with_the_python_remainder(triana_pendulum, tmp_path):
    """The C Remainder (etd4's whole stage) against ETD4.remainder's Python path, from states 1e-8 to
    1 rad off steady spin, with the base chart u_b zero (a step's start) and not: equal to rounding of
    the sums (1e-13 of |L| |z|, the size of the cancelling terms), on the Triana pendulum and a
    four-tank stack with products of inertia, an unsprung pendulum and a slug, and seven pendulums (more
    than the other kernels serve: Dynamics then takes numpy's vectorised torques)."""
    for sm in (triana_pendulum, _mixed_stack(tmp_path), _ring(tmp_path, 7)):
        etd = _etd(sm)
        assert etd._stage != etd.remainder  # the kernel serves this stack
        n = len(etd.lin)
        rng = np.random.default_rng(12)
        for scale in (1e-8, 1e-5, 1e-2, 1.0):
            for base_zero in (True, False):
                z = scale * rng.normal(size=n)
                if base_zero:
                    z[n - 6:] = 0.0
                want = etd.remainder(z)
                got = np.full(n, np.nan)
                etd._stage(z, got)
                size = np.abs(etd.lin).dot(np.abs(z)) + np.abs(want)
                assert np.all(np.abs(got - want) <= 1e-13 * size.max()), (sm.name, scale, base_zero)


def test_the_stage_kernels_zero_chart_shortcut_is_pinocchios_own_value():
    """At u_b = 0 the Remainder writes the base rows as v_b - xi without calling Pinocchio: that is
    what pin.Jlog6(pin.exp6(0)) (v_b - exp6(0).actInv(xi)) gives, bit for bit."""
    rng = np.random.default_rng(13)
    pose = pin.exp6(np.zeros(6))
    assert np.array_equal(pin.Jlog6(pose), np.eye(6))
    for _ in range(20):
        xi = rng.normal(size=6) * 10.0 ** rng.uniform(-3, 2)
        vb = xi + rng.normal(size=6) * 1e-4
        assert np.array_equal(pin.Jlog6(pose).dot(vb - pose.actInv(pin.Motion(xi)).vector), vb - xi)


@needs_c
def test_etd4_stage_kernel_refuses_what_it_cannot_serve(triana_pendulum):
    """Sizes that do not fit one model are refused at construction, arrays of the wrong length or
    type at the call; a state whose chart overflows raises what the Python path raises."""
    etd = _etd(triana_pendulum)
    nv, n = etd.nv, len(etd.lin)
    args = lambda lin: (etd.model, etd.model.createData(), etd.q_eq, etd.v_eq, etd.xi_motion, lin,  # noqa: E731
                        pivots_of(triana_pendulum).table, np.zeros(nv), np.zeros(nv), np.zeros(nv), np.zeros(6),
                        pin.integrate, pin.aba, pin.exp6, pin.Jlog6)
    with pytest.raises(ValueError, match="sizes"):
        kernels.native.Remainder(*args(np.zeros((n - 1, n - 1))))
    with pytest.raises(TypeError, match="keyword"):
        kernels.native.Remainder(*args(np.ascontiguousarray(etd.lin)), strict=True)
    with pytest.raises(ValueError, match="not initialised"):
        kernels.native.Remainder.__new__(kernels.native.Remainder).into(np.zeros(n), np.zeros(n))
    into = kernels.native.Remainder(*args(np.ascontiguousarray(etd.lin))).into
    with pytest.raises(ValueError, match="2 nv"):
        into(np.zeros(n - 1), np.zeros(n - 1))
    with pytest.raises(TypeError, match="float64"):
        into(np.zeros(n, np.float32), np.zeros(n))
    z = np.zeros(n)
    z[nv] = np.inf  # a joint's chart at infinity: math.sin's domain error on both paths
    with pytest.raises(ValueError) as python:
        etd.remainder(z)
    with pytest.raises(ValueError) as native:
        into(z, np.zeros(n))
    assert str(native.value) == str(python.value)


@needs_c
def test_etd4_stage_kernel_refuses_to_be_reentered(triana_pendulum):
    """A Pinocchio callable that re-initialises or re-calls the Remainder from inside its own call
    (which would free or overwrite what the call is reading: an independent review found a heap
    overflow that way) gets a RuntimeError; the object works again afterwards."""
    etd = _etd(triana_pendulum)
    nv, n = etd.nv, len(etd.lin)
    holder = {}

    def args(aba):
        return (etd.model, etd.model.createData(), etd.q_eq, etd.v_eq, etd.xi_motion, np.ascontiguousarray(etd.lin),
                pivots_of(triana_pendulum).table, np.zeros(nv), np.zeros(nv), np.zeros(nv), np.zeros(6),
                pin.integrate, aba, pin.exp6, pin.Jlog6)

    def reinit(*a):
        holder["r"].__init__(*args(pin.aba))
        return pin.aba(*a)

    def recall(*a):
        holder["r"].into(np.zeros(n), np.zeros(n))
        return pin.aba(*a)
    z = 1e-4 * np.random.default_rng(14).normal(size=n)
    want = etd.remainder(z)
    for hostile, message in ((reinit, "__init__ inside"), (recall, "into called inside")):
        holder["r"] = kernels.native.Remainder(*args(hostile))
        with pytest.raises(RuntimeError, match=message):
            holder["r"].into(z, np.zeros(n))
        holder["r"].__init__(*args(pin.aba))
        out = np.zeros(n)
        holder["r"].into(z, out)
        assert np.abs(out - want).max() <= 1e-13 * (np.abs(etd.lin).dot(np.abs(z)).max() + np.abs(want).max())


@needs_c
def test_the_kernels_serve_many_joints_to_rounding_of_the_vectorised_path(tmp_path, monkeypatch):
    """From VECTORISE_FROM joints on, the pure-Python path takes numpy's vectorised torques and chart
    (they beat plain Python floats there, not C: six joints took 30 us a Dynamics.acceleration against
    2 us with the kernels, an independent review). The kernels serve any count: on seven pendulums,
    swung out at random, the accelerations and the chart rows equal the vectorised path's to rounding."""
    from slosh_pin.dynamics import Dynamics
    sm = _ring(tmp_path, 7)
    fast, chart = Dynamics(sm), integrate.LieChart(sm.model)
    assert "acceleration" in vars(fast) and chart.joints_kernel() is kernels.native.jr_inv_rows
    monkeypatch.setattr(pivot, "native", None)
    monkeypatch.setattr(integrate, "native", None)
    slow = Dynamics(sm)
    assert "acceleration" not in vars(slow)
    rng = np.random.default_rng(15)
    model = sm.model
    for _ in range(20):
        q = pin.integrate(model, pin.neutral(model), rng.normal(size=model.nv))
        v = rng.normal(size=model.nv)
        a, b = fast.acceleration(q, v), slow.acceleration(q, v)
        assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()
        u = rng.normal(size=model.nv - 6)
        want, got = np.empty_like(u), np.empty_like(u)
        chart.joints(u, v[6:], want)  # (the module's native is off: the vectorised rows)
        kernels.native.jr_inv_rows(u, v[6:], got)
        assert np.abs(got - want).max() <= 1e-13 * np.abs(want).max()
