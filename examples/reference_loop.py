"""The whole method in one short loop, Pinocchio-examples style: the articulated-body algorithm with
the slosh pivots' spring/damper torques, integrated by RK4 on the configuration manifold
(pin.integrate). The nutation it shows grows at the rate of the linear time constant.

    python examples/reference_loop.py
"""
import math

import numpy as np
import pinocchio as pin

import slosh_pin as sp
from slosh_pin.pivot import pivot_torque, pivots_of
from slosh_pin.spin import initial_state, stack_axes

sm = sp.load("triana_slug")
model, data, pv, axes = sm.model, sm.model.createData(), pivots_of(sm), stack_axes(sm)
w = 2 * math.pi * 60 / 60                                   # 60 rpm in rad/s
q, v = initial_state(sm, w=w, nutation_deg=1.0)             # steady spin plus 1 deg of nutation


def accel(q, v):                                            # ABA with the pivots' torques
    return pin.aba(model, data, q, v, pivot_torque(pv, q, v, model.nv))


def nutation(q, v):                                         # angle between spin axis and H (about CM)
    h = pin.computeCentroidalMomentum(model, data, q, v).angular
    s = data.oMi[1].rotation @ axes.spin
    return math.atan2(np.linalg.norm(np.cross(s, h)), s @ h)


dt, t, log = 0.02, 0.0, []
for _ in range(15000):                                      # 300 s
    a1 = accel(q, v)
    q2, v2 = pin.integrate(model, q, v * dt / 2), v + a1 * dt / 2
    a2 = accel(q2, v2)
    q3, v3 = pin.integrate(model, q, v2 * dt / 2), v + a2 * dt / 2
    a3 = accel(q3, v3)
    q4, v4 = pin.integrate(model, q, v3 * dt), v + a3 * dt
    a4 = accel(q4, v4)
    q = pin.integrate(model, q, (v + 2 * v2 + 2 * v3 + v4) * dt / 6)
    v, t = v + (a1 + 2 * a2 + 2 * a3 + a4) * dt / 6, t + dt
    log.append((t, nutation(q, v)))

t_s, theta = np.array(log).T
keep = t_s > 30.0                                           # past the initial transient
slope = np.polyfit(t_s[keep], np.log(theta[keep]), 1)[0]
print(f"nutation {math.degrees(theta[0]):.3f} -> {math.degrees(theta[-1]):.3f} deg in {t:.0f} s")
print(f"reference loop: tau = {1 / slope:.2f} s; slosh_pin linear: tau = {sp.time_constant(sm, 60).tau_s:.2f} s")
