"""An independent physics check of the engine, written without Pinocchio.

The equations of motion of the two paper models are derived here from first principles and coded in
plain numpy, from the paper's printed parameters (London 2001, and issue 2 section 5), not from our URDF
files: a mistake in the builder, the loader, the pivot torques or the Pinocchio mapping shows up as a
disagreement.

(a) Triana stack: core body (+ the rigid fixed propellant m3) free to translate and rotate, and a
    pendulum on a spherical pivot with spring K = (54.74, 54.74, 0) N m/rad and damper C = 4.569 N m s/rad
    on all three pivot axes. Newton-Euler with the pivot force eliminated (derivation below).
(b) 2-body spherical slug: the paper's velocity equations (2b), (2c), written out as printed.

Derivation of (a). All vectors in core-frame (B) components. Generalised speeds u = (v, w, W):
v velocity of the core origin O (SEP), w core angular velocity, W pendulum angular velocity relative to
the core in the pendulum frame P (so Q W in B, Q = rotation P -> B). These are exactly Pinocchio's
free-flyer twist (root frame, at the root origin) and spherical-joint rate (child frame), so the
accelerations compare one to one: Pinocchio's free-flyer acceleration is d/dt of the B components.
Core (core + m3, rigid): mass m1, CM c1, inertia I1 about c1. Pendulum: mass m2, pivot b, CM at
r2 = b + Q rho, inertia Q I2 Q^T about its CM. With s = (Q W) x (Q rho) (rate of Q rho seen in B) and
d/dt|_N x = d/dt|_B x + w x x:

    a1 = v' + w' x c1 + w x (v + w x c1)                                         core CM acceleration
    a2 = v' + w' x r2 + w x s + (Q W') x (Q rho) + (Q W) x s + w x (v + w x r2 + s) pendulum CM
    alpha2 = w' + Q W' + w x (Q W)                                               pendulum angular acc.

Pivot force F on the pendulum (-F on the core), pivot couple tau_B = Q tau_P on the pendulum (-tau_B on
the core), tau_P = -Jr^-1(theta)^T K theta - C W, theta = log Q: the generalised force of the spring
potential V = 1/2 theta^T K theta, because theta' = Jr^-1(theta) W (checked below by conservation).

    m1 a1 + m2 a2 = 0                                                   (no external force)
    I1 w' + w x I1 w + tau_B + (b - c1) x F = 0,  F = m2 a2             (core, Euler about c1)
    Q^T [I2B alpha2 + (w + Q W) x I2B (w + Q W) + (Q rho) x F] = tau_P (pendulum, Euler about its CM)

Nine equations, affine in (v', w', W'); the matrix is assembled column by column and solved. Translation
is kept (the paper's general model has it): no CM elimination is needed, and the free-flyer linear
acceleration is checked too. Core attitude and position do not enter (no gravity), so the linearisation
state is x = (v, w, W, delta) with Q = exp(delta), delta' = Jr^-1(delta) W, and steady spin
(w = (0, 0, 2 pi), the rest 0) is an equilibrium. The Jacobian is taken by complex-step differentiation
(exact to rounding) of this right-hand side; the nutation mode is the eigenvalue nearest the rigid
stack's i w (IT - Is)/IT (a different selection rule from slosh_pin.linear's energy projection).

Core mass properties: whatever makes the stack at rest match the paper's totals (2989 kg, CM 0.55613 m
from SEP, IT = 1843.5195, Is = 575.4170 kg m^2). With that reading m3, h0 and the fixed mass's inertia
do not enter the dynamics at all (the core absorbs them); only the pendulum's properties matter.
"""
from __future__ import annotations

import numpy as np
import pytest

import slosh_pin as sp
from slosh_pin import stacks
from slosh_pin.dynamics import Dynamics

# --- The paper's numbers (London 2001; issue 2 section 5), typed in again on purpose ---------------
W60 = 2.0 * np.pi                  # 60 rpm in rad/s
M_TOT, IT, IS = 2989.0, 1843.5195, 575.4170
Z_CM, Z_TANK = 0.55613, 1.47617    # m from SEP
M2, L2, H1 = 49.44, 0.1126, 0.06854
M_PROP, IO = 145.0, 1.0281
K_PIV, C_PIV = 54.74, 4.569
I_SS = 0.4 * 145.0 * 0.3556**2     # (2/5) m r^2 = 7.3342 kg m^2
C_F = I_SS * IS * W60 / IT         # Flatley's damping at 60 rpm (Table 1: 14.3836)


# --- SO(3) in plain numpy (complex-safe for complex-step derivatives) ------------------------------
def cross(a, b):
    """a x b for 3-vectors (np.cross is slow on single vectors; complex-safe)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def hat(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]], dtype=np.result_type(a, float))


def _sinc_terms(t2):
    """sin t / t, (1 - cos t) / t^2 and (1/t^2 - (1 + cos t) / (2 t sin t)) as functions of t^2."""
    if abs(t2) < 1e-6:
        return 1 - t2 / 6 + t2**2 / 120, 0.5 - t2 / 24 + t2**2 / 720, 1 / 12 + t2 / 720 + t2**2 / 30240
    t = np.sqrt(t2 + 0j) if np.iscomplexobj(t2) else np.sqrt(t2)
    return np.sin(t) / t, (1 - np.cos(t)) / t2, 1 / t2 - (1 + np.cos(t)) / (2 * t * np.sin(t))


def exp3(d):
    """Rodrigues: rotation matrix of rotation vector d."""
    a, b, _ = _sinc_terms(d @ d)
    h = hat(d)
    return np.eye(3) + a * h + b * (h @ h)


def jr_inv(d):
    """Inverse right Jacobian of SO(3): d' = Jr^-1(d) W for exp(d)^T d/dt exp(d) = hat(W)."""
    _, _, g = _sinc_terms(d @ d)
    h = hat(d)
    return np.eye(3) + 0.5 * h + g * (h @ h)


def quat_matrix(xyzw):
    x, y, z, w = np.asarray(xyzw, float) / np.linalg.norm(xyzw)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def quat_log(xyzw):
    """Rotation vector (angle in [0, pi]) of a unit quaternion (x, y, z, w)."""
    q = np.asarray(xyzw, float) / np.linalg.norm(xyzw)
    if q[3] < 0:
        q = -q
    s = np.linalg.norm(q[:3])
    return np.zeros(3) if s == 0 else 2 * np.arctan2(s, q[3]) * q[:3] / s


def shift(m, d):
    return m * (d @ d * np.eye(3) - np.outer(d, d))


# --- (a) Triana pendulum stack ---------------------------------------------------------------------
def triana_pendulum_params(pendulum_transverse=0.0, pendulum_spin=None, pivot_above=False,
                           stiffness=(K_PIV, K_PIV, 0.0), damping=(C_PIV,) * 3, it=IT, i_s=IS):
    """Core (core + m3) and pendulum from the paper's totals. Pendulum: point mass plus Io's share
    m2/145 about z (literal reading) unless told otherwise; pivot h1 below (or above) the tank centre,
    bob L2 below the pivot (toward SEP)."""
    spin = IO * M2 / M_PROP if pendulum_spin is None else pendulum_spin
    b = np.array([0, 0, Z_TANK + (H1 if pivot_above else -H1)])
    rho = np.array([0, 0, -L2])
    i2 = np.diag([pendulum_transverse, pendulum_transverse, spin])
    cm = np.array([0, 0, Z_CM])
    r2 = b + rho
    m1 = M_TOT - M2
    c1 = (M_TOT * cm - M2 * r2) / m1
    i1 = np.diag([it, it, i_s]) - i2 - shift(M2, r2 - cm) - shift(m1, c1 - cm)
    return dict(m1=m1, c1=c1, i1=i1, m2=M2, b=b, rho=rho, i2=i2,
                k=np.asarray(stiffness, float), c=np.asarray(damping, float))


def pendulum_accel(p, v, w, om, rot, theta):
    """(v', w', W') of the core + pendulum (module docstring); rot = Q, theta = log Q."""
    tau_p = -jr_inv(theta).T @ (p["k"] * theta) - p["c"] * om
    return pendulum_accel_torque(p, v, w, om, rot, tau_p)


def pendulum_accel_torque(p, v, w, om, rot, tau_p):
    """(v', w', W') for a given pivot torque tau_p on the pendulum (pendulum frame, N m)."""
    m1, c1, i1, m2, b, rho, i2 = (p[k] for k in ("m1", "c1", "i1", "m2", "b", "rho", "i2"))
    qom = rot @ om
    rho_b = rot @ rho
    r2 = b + rho_b
    s = cross(qom, rho_b)
    wp = w + qom
    i2b = rot @ i2 @ rot.T
    tau_b = rot @ tau_p

    def residual(yd):
        vd, wd, omd = yd[:3], yd[3:6], yd[6:]
        a1 = vd + cross(wd, c1) + cross(w, v + cross(w, c1))
        a2 = (vd + cross(wd, r2) + cross(w, s) + cross(rot @ omd, rho_b) + cross(qom, s)
              + cross(w, v + cross(w, r2) + s))
        alpha2 = wd + rot @ omd + cross(w, qom)
        f = m2 * a2
        e1 = m1 * a1 + m2 * a2
        e2 = i1 @ wd + cross(w, i1 @ w) + tau_b + cross(b - c1, f)
        e3 = rot.T @ (i2b @ alpha2 + cross(wp, i2b @ wp) + cross(rho_b, f)) - tau_p
        return np.concatenate([e1, e2, e3])

    dt = np.result_type(v, w, om, rot, float)
    r0 = residual(np.zeros(9, dtype=dt))
    mat = np.array([residual(np.eye(9)[k].astype(dt)) - r0 for k in range(9)]).T
    return np.linalg.solve(mat, -r0)


def pendulum_rhs(p, x):
    """x = (v, w, W, delta), Q = exp(delta): the reduced state of the linearisation."""
    v, w, om, d = x[:3], x[3:6], x[6:9], x[9:]
    acc = pendulum_accel(p, v, w, om, exp3(d), d)
    return np.concatenate([acc, jr_inv(d) @ om])


def pendulum_energy(p, x):
    v, w, om, d = x[:3], x[3:6], x[6:9], x[9:]
    rot = exp3(d)
    rho_b = rot @ p["rho"]
    v1 = v + cross(w, p["c1"])
    v2 = v + cross(w, p["b"] + rho_b) + cross(rot @ om, rho_b)
    wp = w + rot @ om
    return 0.5 * (p["m1"] * v1 @ v1 + w @ p["i1"] @ w + p["m2"] * v2 @ v2 + wp @ rot @ p["i2"] @ rot.T @ wp
                  + d @ (p["k"] * d))


def pendulum_momentum(p, x):
    """(linear, angular about the system CM), B components."""
    v, w, om, d = x[:3], x[3:6], x[6:9], x[9:]
    rot = exp3(d)
    rho_b = rot @ p["rho"]
    r1, r2 = p["c1"], p["b"] + rho_b
    v1 = v + cross(w, r1)
    v2 = v + cross(w, r2) + cross(rot @ om, rho_b)
    mt = p["m1"] + p["m2"]
    rc = (p["m1"] * r1 + p["m2"] * r2) / mt
    lin = p["m1"] * v1 + p["m2"] * v2
    vc = lin / mt
    ang = (p["m1"] * cross(r1 - rc, v1 - vc) + p["m2"] * cross(r2 - rc, v2 - vc) + p["i1"] @ w
           + rot @ p["i2"] @ rot.T @ (w + rot @ om))
    return lin, ang


def jacobian(f, x0, h=1e-30):
    """Complex-step Jacobian of f at x0 (exact to rounding)."""
    return np.array([np.imag(f(x0 + 1j * h * np.eye(len(x0))[k])) / h for k in range(len(x0))]).T


def nutation_eigenvalue(lam, w, it, i_s):
    """Eigenvalue nearest the rigid stack's body-frame nutation i w (IT - Is)/IT; checks it is isolated."""
    target = 1j * w * (it - i_s) / it
    dist = np.abs(lam - target)
    order = np.argsort(dist)
    assert dist[order[1]] > 10 * dist[order[0]], "nutation mode not isolated"
    return lam[order[0]]


def pendulum_linear(p, w=W60, it=IT, i_s=IS):
    """(tau s, frequency rad/s, all eigenvalues) of the linearisation about steady spin at w."""
    x0 = np.zeros(12)
    x0[5] = w
    assert np.abs(pendulum_rhs(p, x0)).max() < 1e-12  # steady spin is an equilibrium
    lam = np.linalg.eigvals(jacobian(lambda x: pendulum_rhs(p, x), x0.astype(complex)))
    ln = nutation_eigenvalue(lam, w, it, i_s)
    return 1 / ln.real, abs(ln.imag), lam


# --- (b) 2-body spherical slug, the paper's (2b), (2c) ---------------------------------------------
def slug_accel(w1, om_b, i_sys, i_ss, c):
    """(w1', W_B') from (2b) (I - Iss) w1' = -w1 x I w1 + c W and (2c) Iss W' = -Iss w1' - w1 x Iss W - c W;
    W_B is the slug's rate relative to the core in core axes, I the system inertia about the CM."""
    iss = i_ss * np.eye(3)
    w1d = np.linalg.solve(i_sys - iss, -cross(w1, i_sys @ w1) + c * om_b)
    omd = np.linalg.solve(iss, -iss @ w1d - cross(w1, iss @ om_b) - c * om_b)
    return w1d, omd


def slug_linear(w=W60, it=IT, i_s=IS, i_ss=I_SS, c=C_F):
    i_sys = np.diag([it, it, i_s])

    def f(x):
        return np.concatenate(slug_accel(x[:3], x[3:], i_sys, i_ss, c))

    x0 = np.zeros(6, complex)
    x0[2] = w
    lam = np.linalg.eigvals(jacobian(f, x0))
    ln = nutation_eigenvalue(lam, w, it, i_s)
    return 1 / ln.real, abs(ln.imag)


# --- Self-consistency of the independent equations (no slosh_pin involved) ------------------------
def _random_pendulum_state(rng, angle=0.8):
    d = rng.normal(size=3)
    d *= angle / np.linalg.norm(d)
    return np.concatenate([rng.normal(size=3), [0.3, -0.2, W60] + 0.2 * rng.normal(size=3),
                           rng.normal(size=3), d])


def _rate(fun, x, f, h=1e-30):
    """d/dt fun(x(t)) along x' = f, by a complex step (exact to rounding)."""
    return np.imag(np.asarray(fun(x + 1j * h * f))) / h


def test_jr_inv_is_the_kinematics_of_exp():
    rng = np.random.default_rng(1)
    for _ in range(3):
        d, om = rng.normal(size=3), rng.normal(size=3)
        h = 1e-6
        lhs = exp3(d).T @ exp3(d + h * jr_inv(d) @ om)
        assert lhs == pytest.approx(exp3(h * om), abs=1e-11)


def test_own_equations_conserve_energy_and_momenta():
    """Undamped: dE/dt = 0; damped: dE/dt = -W.C W; always dP/dt = -w x P and dH/dt = -w x H (B frame).
    This checks the derivation (accelerations, spring generalised force) before any comparison."""
    rng = np.random.default_rng(2)
    for damping in ((0.0,) * 3, (C_PIV,) * 3):
        p = triana_pendulum_params(damping=damping, stiffness=(K_PIV, 0.6 * K_PIV, 10.0))
        p["i2"] = np.array([[0.3, 0.05, 0.01], [0.05, 0.2, 0.02], [0.01, 0.02, 0.35]])  # general inertia
        for _ in range(3):
            x = _random_pendulum_state(rng)
            f = pendulum_rhs(p, x)
            e_dot = _rate(lambda y: pendulum_energy(p, y), x, f)
            power = -x[6:9] @ (p["c"] * x[6:9])
            assert e_dot == pytest.approx(power, rel=1e-10, abs=1e-10 * pendulum_energy(p, x))
            lin, ang = pendulum_momentum(p, x)
            dlin = _rate(lambda y: pendulum_momentum(p, y)[0], x, f)
            dang = _rate(lambda y: pendulum_momentum(p, y)[1], x, f)
            assert dlin + cross(x[3:6], lin) == pytest.approx(np.zeros(3), abs=1e-10 * np.abs(lin).max())
            assert dang + cross(x[3:6], ang) == pytest.approx(np.zeros(3), abs=1e-10 * np.abs(ang).max())


def test_own_core_matches_the_paper_totals():
    p = triana_pendulum_params()
    mt = p["m1"] + p["m2"]
    r2 = p["b"] + p["rho"]
    rc = (p["m1"] * p["c1"] + p["m2"] * r2) / mt
    i_tot = p["i1"] + shift(p["m1"], p["c1"] - rc) + p["i2"] + shift(p["m2"], r2 - rc)
    assert mt == pytest.approx(M_TOT) and rc == pytest.approx([0, 0, Z_CM], abs=1e-12)
    assert np.diag(i_tot) == pytest.approx([IT, IT, IS], rel=1e-13)
    # the paper's remark on h0: propellant CM 0.25846 m below the tank centre (pivot below the centre)
    prop_cm = (M2 * r2[2] + (M_PROP - M2) * (Z_TANK - 0.29847)) / M_PROP
    assert Z_TANK - prop_cm == pytest.approx(0.25846, abs=2e-5)


def test_paper_slug_equations_are_momentum_balance():
    """(2b)+(2c) imply d/dt (I w1 + Iss W) = -w1 x (I w1 + Iss W): system angular momentum conserved."""
    rng = np.random.default_rng(3)
    i_sys = np.diag([IT, IT, IS])
    w1, om = np.array([0.1, -0.05, W60]), rng.normal(size=3)
    w1d, omd = slug_accel(w1, om, i_sys, I_SS, C_F)
    h = i_sys @ w1 + I_SS * om
    assert i_sys @ w1d + I_SS * omd + cross(w1, h) == pytest.approx(np.zeros(3), abs=1e-12)


# --- Against slosh_pin -----------------------------------------------------------------------------
def _pin_state_pendulum(rng, sm, angle):
    """Random Pinocchio (q, v) for triana_pendulum and the same state in this file's variables."""
    q = np.zeros(sm.model.nq)
    q[:3] = rng.normal(size=3)
    qb = rng.normal(size=4)
    q[3:7] = qb / np.linalg.norm(qb)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    q[7:11] = np.concatenate([np.sin(angle / 2) * axis, [np.cos(angle / 2)]])
    v = np.concatenate([rng.normal(size=3), [0.3, -0.2, W60] + 0.3 * rng.normal(size=3), rng.normal(size=3)])
    return q, v


@pytest.mark.parametrize("angle", [0.0, 0.05, 0.7, 2.6])
def test_pendulum_accelerations_match_pinocchio(triana_pendulum, angle):
    """Full nonlinear accelerations at random states, pivot deflections up to 2.6 rad (where Jlog3 and
    the anisotropic spring matter): Pinocchio ABA + slosh_pin pivot torques vs the Newton-Euler above."""
    rng = np.random.default_rng(int(angle * 100) + 7)
    dyn = Dynamics(triana_pendulum)
    p = triana_pendulum_params()
    for _ in range(3):
        q, v = _pin_state_pendulum(rng, triana_pendulum, angle)
        a_pin = dyn.acceleration(q, v)
        a_own = pendulum_accel(p, v[:3], v[3:6], v[6:9], quat_matrix(q[7:11]), quat_log(q[7:11]))
        assert a_pin == pytest.approx(a_own, rel=1e-9, abs=1e-9 * np.abs(a_own).max())


def test_slug_accelerations_match_paper_equations(triana_slug):
    """Paper (2a)-(2c) vs Pinocchio on triana_slug. Mapping: W_B = Q W_P and W_P' = Q^T W_B'; the SEP
    origin's twist follows from the CM moving uniformly (2a): v' = -w x (v + w x c) - w' x c."""
    rng = np.random.default_rng(4)
    dyn = Dynamics(triana_slug)
    i_sys = np.diag([IT, IT, IS])
    c = np.array([0, 0, Z_CM])
    for _ in range(4):
        q = np.zeros(triana_slug.model.nq)
        q[:3] = rng.normal(size=3)
        q[3:7] = rng.normal(size=4)
        q[7:11] = rng.normal(size=4)
        q[3:7] /= np.linalg.norm(q[3:7])
        q[7:11] /= np.linalg.norm(q[7:11])
        v = np.concatenate([rng.normal(size=3), [0.2, 0.1, W60] + 0.3 * rng.normal(size=3), rng.normal(size=3)])
        rot = quat_matrix(q[7:11])
        w1, om_b = v[3:6], rot @ v[6:9]
        w1d, omd_b = slug_accel(w1, om_b, i_sys, I_SS, C_F)
        vd = -cross(w1, v[:3] + cross(w1, c)) - cross(w1d, c)
        a_own = np.concatenate([vd, w1d, rot.T @ omd_b])
        assert dyn.acceleration(q, v) == pytest.approx(a_own, rel=1e-9, abs=1e-10)


def test_pendulum_linearisation_matches_slosh_pin(triana_pendulum):
    """The whole spectrum (12 eigenvalues) and the nutation mode: independent complex-step Jacobian of
    the Newton-Euler equations vs slosh_pin.linearize (computeABADerivatives + pivot Jacobians)."""
    tau, freq, lam = pendulum_linear(triana_pendulum_params())
    lin = sp.linearize(triana_pendulum, 60)
    assert lin.tau_s == pytest.approx(tau, rel=1e-6)
    assert lin.frequency_rad_s == pytest.approx(freq, rel=1e-9)
    key = lambda z: (round(z.imag, 6), round(z.real, 6))
    assert np.array(sorted(lin.eigenvalues, key=key)) == pytest.approx(np.array(sorted(lam, key=key)), abs=1e-8)
    # the literal model's number (the paper's simulate-and-fit printed 1681 s; see the review report)
    assert tau == pytest.approx(1633.64, abs=0.01)
    assert freq == pytest.approx(4.32378, abs=1e-5)


@pytest.mark.parametrize("name, i_spin, i_t, tau_houghton", [
    ("fuse_prefire", 885.0, 4602.0, 2126.0), ("fuse_burnout", 546.0, 2096.0, 1058.0),
    ("fuse_separation", 500.0, 1450.0, 826.0)])
def test_fuse_slug_linearisation_matches_paper_equations(name, i_spin, i_t, tau_houghton):
    """Table 2 stacks: (2b), (2c) with I_ss recovered from Houghton's three time constants by inverting
    Flatley's tau_min (the paper does not give FUSE's I_ss) and c = c_F, vs slosh_pin.linearize."""
    table = [(885.0, 4602.0, 2126.0), (546.0, 2096.0, 1058.0), (500.0, 1450.0, 826.0)]
    i_ss = np.mean([2 * it**2 / (tau * W60 * (it - isp)) for isp, it, tau in table])
    tau, freq = slug_linear(it=i_t, i_s=i_spin, i_ss=i_ss, c=i_ss * i_spin * W60 / i_t)
    lin = sp.linearize(sp.load(name), 60)
    assert lin.tau_s == pytest.approx(tau, rel=1e-6)
    assert lin.frequency_rad_s == pytest.approx(freq, rel=1e-9)
    assert tau == pytest.approx(tau_houghton, rel=1e-3)


def test_slug_linearisation_matches_slosh_pin(triana_slug):
    tau, freq = slug_linear()
    lin = sp.linearize(triana_slug, 60)
    assert lin.tau_s == pytest.approx(tau, rel=1e-6)
    assert lin.frequency_rad_s == pytest.approx(freq, rel=1e-9)
    # Flatley's energy-sink estimate (Table 1: 116.32 s) is a first-order approximation of this
    tau_min = 2 * IT**2 / (I_SS * W60 * (IT - IS))
    assert tau == pytest.approx(tau_min, rel=1e-3)
    assert tau == pytest.approx(116.368, abs=1e-3)


VARIANTS = {  # (builder keyword arguments, the same choice in this file's parameters)
    "pendulum transverse = Io m2/145": (dict(pendulum_transverse=IO * M2 / M_PROP),
                                        dict(pendulum_transverse=IO * M2 / M_PROP)),
    "pendulum transverse = Io": (dict(pendulum_transverse=IO), dict(pendulum_transverse=IO)),
    "pendulum spin = 1e-3 (near zero)": (dict(pendulum_spin=1e-3), dict(pendulum_spin=1e-3)),
    "pendulum spin = Io": (dict(pendulum_spin=IO), dict(pendulum_spin=IO)),
    "pivot above the tank centre": (dict(pivot_above=True), dict(pivot_above=True)),
}


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_builder_variants_match_own_model(name, tmp_path):
    """The sensitivity-study variants written by slosh_pin.builder give the same tau as this file's model
    with the same choice (so docs/validation.md's sensitivity table is right, whatever the paper meant)."""
    kw_builder, kw_own = VARIANTS[name]
    path = tmp_path / "variant.urdf"
    path.write_text(stacks.triana_pendulum(**kw_builder))
    lin = sp.linearize(sp.load(path), 60)
    tau, freq, _ = pendulum_linear(triana_pendulum_params(**kw_own))
    assert lin.tau_s == pytest.approx(tau, rel=1e-6)
    assert lin.frequency_rad_s == pytest.approx(freq, rel=1e-9)


def test_simulation_matches_own_integration(triana_pendulum):
    """slosh_pin.simulate (initial condition, RKMK on the Lie group, nutation angle from the centroidal
    momentum) vs this file's equations integrated by SciPy's DOP853 from the state built here: 1 degree
    of nutation set by the transverse rate tan(1 deg) Is w / IT, CM at rest; 20 s."""
    from scipy.integrate import solve_ivp

    hist = sp.simulate(triana_pendulum, 60, nutation_deg=1.0, duration=20.0, rtol=1e-10)
    v0 = hist.v[0]
    assert hist.q[0][7:11] == pytest.approx([0, 0, 0, 1])  # pendulum at its neutral pose
    w_t = IS * W60 * np.tan(np.radians(1.0)) / IT
    assert v0[5] == pytest.approx(W60, rel=1e-14) and np.hypot(v0[3], v0[4]) == pytest.approx(w_t, rel=1e-12)
    x0 = np.zeros(12)
    x0[3:6] = v0[3:6]
    x0[:3] = -cross(x0[3:6], np.array([0, 0, Z_CM]))  # the system CM at rest
    assert v0[:3] == pytest.approx(x0[:3], abs=1e-14) and not v0[6:].any()
    p = triana_pendulum_params()
    sol = solve_ivp(lambda t, x: pendulum_rhs(p, x), (0, hist.t[-1]), x0, method="DOP853",
                    rtol=1e-11, atol=1e-12, t_eval=hist.t)

    def nut(x):
        h = pendulum_momentum(p, x)[1]
        return np.arctan2(np.hypot(h[0], h[1]), h[2])

    own = np.array([nut(x) for x in sol.y.T])
    assert own[0] == pytest.approx(np.radians(1.0), rel=1e-12)
    assert hist.nutation == pytest.approx(own, rel=1e-9)
    assert hist.v[-1] == pytest.approx(sol.y[:9, -1], abs=1e-9)
    assert np.array([quat_log(q[7:11]) for q in hist.q[-3:]]) == pytest.approx(sol.y[9:, -3:].T, abs=1e-9)


@pytest.mark.parametrize("k, c", [(54.74, 13.147), (54.74, 0.05), (54.74, 150.0), (12.0, 4.569), (20.0, 1.0),
                                  (400.0, 40.0)])
def test_nutation_mode_selection_across_pivot_parameters(triana_pendulum, k, c):
    """slosh_pin.linear picks the nutation mode by kinetic-energy projection; here it is the eigenvalue
    nearest the rigid stack's (isolated by 10x). Same eigenvalue over the Fig. 5 / Fig. 6 parameter range,
    including c = 13.147 N m s/rad, where the literal model's tau is smallest (1013.4 s; paper 1043).
    (Stiffness stays above k_c = 9.88 N m/rad: below it the on-axis pose tips over and slosh_pin linearises
    about the off-axis pose instead: tests/test_stability.py.)"""
    lin = sp.linearize(triana_pendulum.with_params(tank_pivot_stiffness=(k, k, 0.0), tank_pivot_damping=c), 60)
    tau, freq, _ = pendulum_linear(triana_pendulum_params(stiffness=(k, k, 0.0), damping=(c,) * 3))
    assert lin.tau_s == pytest.approx(tau, rel=1e-6)
    assert lin.frequency_rad_s == pytest.approx(freq, rel=1e-9)
    if (k, c) == (54.74, 13.147):
        assert tau == pytest.approx(1013.38, abs=0.01)
