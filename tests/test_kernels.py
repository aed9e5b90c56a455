"""The optional C kernels (slosh_pin/_kernels.c) against the plain-float Python path they replace:
the same arithmetic, so the same bits, joint by joint and over a whole run."""
import math

import numpy as np
import pinocchio as pin
import pytest

import slosh_pin as sp
from slosh_pin import integrate, kernels, pivot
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
    """A whole default time constant (etd4, the chart and the torques at every stage) and a fixed-step
    rk8 run: identical with the C kernels and with the Python path; a non-contiguous rate vector
    falls back to Python with the same torque."""
    with_c = sp.time_constant(triana_pendulum, 60.0, "simulate")
    run_c = sp.simulate(triana_pendulum, 60.0, nutation_deg=1.0, duration=20.0)
    monkeypatch.setattr(pivot, "native", None)
    monkeypatch.setattr(integrate, "native", None)
    without = sp.time_constant(triana_pendulum, 60.0, "simulate")
    run_py = sp.simulate(triana_pendulum, 60.0, nutation_deg=1.0, duration=20.0)
    assert with_c.tau_s == without.tau_s and with_c.tau_err_s == without.tau_err_s
    np.testing.assert_array_equal(with_c.detail[1].q, without.detail[1].q)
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
