"""The RKMK integrator converges at its design order on the Lie group, and its default step is
accurate: the spurious growth a first-order scheme would add (~w_n^2 dt / 2) is absent."""
import numpy as np
import pinocchio as pin
import pytest

import slosh_pin as sp
from slosh_pin.dynamics import Dynamics
from slosh_pin.integrate import rkmk_step, tableau
from slosh_pin.simulate import default_step
from slosh_pin.spin import initial_state
from slosh_pin.steady import SteadySpin


def _final_state(sm, integrator, h, t_end=20.0):
    dyn = Dynamics(sm)
    q, v = initial_state(sm, w=2 * np.pi, nutation_deg=5.0)
    v = v.copy()
    v[6:9] = [0.3, -0.2, 0.5]   # excite the pendulum too
    tab = tableau(integrator)
    for _ in range(int(round(t_end / h))):
        q, v = rkmk_step(sm.model, dyn.acceleration, q, v, h, tab)
    return q, v


def _error(sm, a, b):
    return np.linalg.norm(np.concatenate([pin.difference(sm.model, a[0], b[0]), a[1] - b[1]]))


@pytest.mark.parametrize("integrator, steps", [("rk4", (0.04, 0.02, 0.01)), ("rk8", (0.16, 0.08, 0.04))])
def test_convergence_order(triana_pendulum, integrator, steps):
    ref = _final_state(triana_pendulum, integrator, steps[-1] / 4)
    errs = [_error(triana_pendulum, _final_state(triana_pendulum, integrator, h), ref) for h in steps]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    expected = tableau(integrator).order
    assert np.all(orders > expected - 0.5), (errs, orders)


def test_quaternions_stay_unit(triana_pendulum):
    q, _ = _final_state(triana_pendulum, "rk8", 0.05)
    assert np.linalg.norm(q[3:7]) == pytest.approx(1.0, abs=1e-14)
    assert np.linalg.norm(q[7:11]) == pytest.approx(1.0, abs=1e-14)


def test_default_step_gives_step_independent_tau(triana_pendulum):
    """Halving the default step changes the fitted tau by < 0.01%."""
    h0 = default_step(SteadySpin(triana_pendulum, w=2 * np.pi))
    taus = [sp.time_constant(triana_pendulum, 60, "simulate", duration=200.0, dt=h).tau_s
            for h in (h0, h0 / 2)]
    assert taus[0] == pytest.approx(taus[1], rel=1e-4)


def test_first_order_scheme_would_be_wrong(triana_pendulum):
    """Why high order matters: a first-order (Lie-Euler) scheme at the rk4 step adds a spurious growth
    rate of about w_n^2 dt / 2, tens of times the physical 1/tau; RKMK does not."""
    from slosh_pin.fit import fit_time_constant
    from slosh_pin.integrate import Tableau
    from slosh_pin.simulate import STEP_FACTOR
    from slosh_pin.spin import nutation_angle, stack_axes
    sm = triana_pendulum
    lin = sp.linearize(sm, 60)
    h = STEP_FACTOR["rk4"] / lin.fastest_rate
    euler = Tableau(np.zeros((1, 1)), np.ones(1), np.zeros(1), 1)
    dyn = Dynamics(sm)
    axis = stack_axes(sm).spin
    q, v = initial_state(sm, w=2 * np.pi, nutation_deg=1.0)
    t, nut = [], []
    for k in range(int(20 / h)):
        q, v = rkmk_step(sm.model, dyn.acceleration, q, v, h, euler)
        if k % 10 == 0:
            hw = dyn.momentum(q, v)[1]
            t.append((k + 1) * h)
            nut.append(nutation_angle(dyn.base_rotation(q).T @ hw, axis))
    spurious = 1 / fit_time_constant(np.array(t), np.array(nut)).tau_s - 1 / lin.tau_s
    predicted = lin.frequency_rad_s**2 * h / 2
    assert spurious > 20 / lin.tau_s
    assert spurious == pytest.approx(predicted, rel=0.3)
