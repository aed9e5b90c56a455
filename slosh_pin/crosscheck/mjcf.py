"""The same stack in MuJoCo: a converter from our URDF convention to MJCF, and a MuJoCo runner.

This is the independent-engine cross-check (issue 5) and the peer engine of ``benchmarks/``. MuJoCo is
an optional, test/benchmark-only dependency (the ``crosscheck`` extra): this module never imports it at
import time, only inside the functions that run it (:func:`compile_model` and everything after it), so
the converter (:func:`to_mjcf`) works without it.

The converter reads the URDF itself (after :func:`slosh_pin.urdf.load_urdf` has validated it) instead
of copying the Pinocchio model, so that the URDF tree, the fixed-joint merging and the origin
transforms are redone by MuJoCo's compiler, independently of our loader:

* the root link becomes a body with a ``<freejoint/>`` at the world origin (body frame = link frame);
* a ``fixed`` joint becomes a child body without a joint (MuJoCo welds it to its parent);
* a ``floating`` joint with its ``<slosh>`` becomes a child body with a ``ball`` joint at its origin
  (the pivot; the ball rotates about the child frame's axes, qvel = child-frame relative rate, like
  Pinocchio's spherical joint);
* ``<option gravity="0 0 0" integrator="RK4">``; no geoms, contacts off.

Pivot spring and damper (N m/rad, N m s/rad, about the pivot's x, y, z). Ours
(:mod:`slosh_pin.pivot`) is ``tau = -Jlog3(R)^T K theta - C omega``, theta = log(R). In MuJoCo:

* ``pivot="ball"``, isotropic K and C: the ball joint's own ``stiffness``/``damping``. MuJoCo's ball
  spring is ``tau = -k theta`` (``mju_subQuat``), one scalar k per joint; since ``Jlog3^T theta =
  theta`` exactly, this IS ours, at any angle (tests/test_mujoco.py);
* ``pivot="ball"``, anisotropic K (Triana's k, k, 0: no spring about the swirl axis z) cannot be a
  ball-joint attribute: one affine ``<general>`` actuator per axis with ``gear`` = that axis (MuJoCo's
  ball transmission has length ``gear . theta`` and moment ``gear``) gives ``tau = -K theta - C omega``.
  With ``Jlog3(theta)^T = I - [theta]x / 2 + O(theta^2)``:

      tau_ours - tau_mujoco = (1/2) theta x (K theta) + O(|theta|^3)

  a second-order difference, and not a small one in practice: MuJoCo's law is not a potential force,
  and for K = (k, k, 0) it is ``(k/2) psi (-theta_y, theta_x, 0)`` for a swirl angle psi, a circulatory
  torque on the tilt. The swirl is a neutral coordinate that drifts steadily under spin (Triana:
  psi ~ -0.025 rad after 300 s, in both engines), so the difference grows along the run and biases the
  fitted time constant progressively (Triana disc: -0.7% over 150 s, -1.4% over 300 s, -3.0% over 600 s;
  slosh_pin with MuJoCo's law substituted gives the same numbers, so that is all of it);
* ``pivot="hinges"`` (the default, ``"auto"``, for anisotropic K): an x-y-z chain of hinges at the pivot,
  R = Rx(a) Ry(b) Rz(g), each with its own stiffness and damping. Its spring 1/2 (Kx a^2 + Ky b^2 +
  Kz g^2) is a potential force like ours; the two potentials differ at third order, by
  1/2 (Kx - Ky + Kz) a b g + O(theta^4), so the torques differ at second order except for Triana's
  K = (k, k, 0), where the cubic terms cancel and the torques agree to O(theta^3), and the spring does
  not depend on the swirl g at all. The time constant agrees with ours to < 0.07% at every duration.
  Its damper is -C (a', b', g') on the hinge rates where ours is -J^T C J (a', b', g'), with
  ``J^T J = I + sin(b) (e_x e_z^T + e_z e_x^T)`` (isotropic C): that changes the (second-order) swirl
  drift, not the nutation growth.

In every form the linearisation about steady spin is ours exactly.

MuJoCo refuses inertias that no real mass distribution has (a principal moment larger than the sum
of the other two, or a moving body with zero inertia): the bundled ``triana_pendulum`` (the paper's
point-mass pendulum carrying a spin moment, inertia 0, 0, 0.35 kg m^2, which slosh_pin's loader accepts
as a lumped-fluid parameter of a pendulum) is one. :func:`to_mjcf` says so
with a :class:`~slosh_pin.errors.SloshModelError` naming the link, instead of letting MuJoCo "balance"
the inertia (which would silently simulate a different stack).
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SloshModelError
from ..fit import Fit, fit_time_constant
from ..models import resolve
from ..so3 import euler_rate_matrix, joint_rotation
from ..spin import StackAxes, nutation_angle
from ..units import rpm_to_rad_s
from ..urdf import ROOT_ANGULAR, ROOT_LINEAR, ROOT_POSITION, ROOT_QUATERNION, SloshModel, load_urdf

#: MuJoCo's own bound (mjMINVAL) below which a moving body's principal moment is "zero".
MJ_MINVAL = 1e-15


# --- URDF side (no Pinocchio, no MuJoCo) ----------------------------------------------------------

def _floats(text, n, default):
    if text is None:
        return np.array(default, float)
    return np.array([float(x) for x in text.split()], float).reshape(n)


def rpy_matrix(rpy) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw (rad) -> rotation matrix Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def matrix_quat(rot: np.ndarray) -> np.ndarray:
    """Rotation matrix -> unit quaternion (w, x, y, z), MuJoCo's order, w >= 0."""
    m = rot
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax([m[0, 0], m[1, 1], m[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0] * 4
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q = np.array(q)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def _num(x: float) -> str:
    return repr(float(x))  # round-trip precision: the MJCF must be the same numbers as the URDF


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


@dataclass(frozen=True)
class _Pivot:
    stiffness: tuple
    damping: tuple


def _inertial_xml(link: ET.Element, source: str, moving: bool) -> str:
    """MJCF <inertial> of a URDF link (pos, quat, mass, diag/fullinertia), or '' without one."""
    name = link.get("name")
    inertial = link.find("inertial")
    if inertial is None:
        return ""
    origin = inertial.find("origin")
    xyz = _floats(None if origin is None else origin.get("xyz"), 3, [0, 0, 0])
    rpy = _floats(None if origin is None else origin.get("rpy"), 3, [0, 0, 0])
    mass = float(inertial.find("mass").get("value"))
    el = inertial.find("inertia")
    c = {k: (0.0 if el is None or el.get(k) is None else float(el.get(k)))
         for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    moments = np.linalg.eigvalsh(np.array([[c["ixx"], c["ixy"], c["ixz"]],
                                           [c["ixy"], c["iyy"], c["iyz"]],
                                           [c["ixz"], c["iyz"], c["izz"]]]))
    a, b, cc = sorted(moments)
    scale = max(cc, MJ_MINVAL)
    if a + b < cc - 1e-12 * scale:
        raise SloshModelError(
            f"{source}: link {name!r} <inertial>: principal moments {a:.6g}, {b:.6g}, {cc:.6g} kg m^2 "
            "violate the triangle inequality: slosh_pin accepts that for a pendulum (a lumped-fluid "
            "parameter), but MuJoCo has only rigid bodies and refuses it, and 'balancing' the inertia "
            "would simulate a different stack")
    if moving and a < MJ_MINVAL:
        raise SloshModelError(
            f"{source}: link {name!r} <inertial>: a principal moment is zero "
            f"({a:.3g}, {b:.3g}, {cc:.3g} kg m^2); MuJoCo needs a moving body's inertia > 0")
    if c["ixy"] == c["ixz"] == c["iyz"] == 0.0:  # keep the numbers exactly (a disc is A + B = C)
        quat = matrix_quat(rpy_matrix(rpy))
        inertia = f'quat="{_vec(quat)}" diaginertia="{_vec([c["ixx"], c["iyy"], c["izz"]])}"'
    else:  # MJCF allows no quat with fullinertia: rotate into the link frame; order ixx iyy izz ixy ixz iyz
        rot = rpy_matrix(rpy)
        full = rot @ np.array([[c["ixx"], c["ixy"], c["ixz"]], [c["ixy"], c["iyy"], c["iyz"]],
                               [c["ixz"], c["iyz"], c["izz"]]]) @ rot.T
        inertia = f'fullinertia="{_vec([full[0, 0], full[1, 1], full[2, 2], full[0, 1], full[0, 2], full[1, 2]])}"'
    return f'<inertial pos="{_vec(xyz)}" mass="{_num(mass)}" {inertia}/>'


def _isotropic(v) -> bool:
    return v[0] == v[1] == v[2]


PIVOTS = ("auto", "ball", "hinges")


def _pivot_joints(jn: str, pv: _Pivot, pivot: str, actuators: list) -> list[str]:
    """MJCF joint lines of one slosh pivot (see the module doc), appending any actuators."""
    k, c = pv.stiffness, pv.damping
    if pivot == "hinges" or (pivot == "auto" and not _isotropic(k)):
        # Tait-Bryan x-y-z chain: R = Rx(a) Ry(b) Rz(g) (MuJoCo composes a body's joints in order,
        # each axis in the frame left by the previous ones); per-axis springs are potential forces.
        return [f'<joint name="{jn}_{ax}" type="hinge" axis="{_vec(np.eye(3)[i])}" pos="0 0 0" '
                f'stiffness="{_num(k[i])}" damping="{_num(c[i])}"/>' for i, ax in enumerate("xyz")]
    attrs = ""
    if _isotropic(k):
        attrs += f' stiffness="{_num(k[0])}"'
    if _isotropic(c):
        attrs += f' damping="{_num(c[0])}"'
    for axis in range(3):
        ki = 0.0 if _isotropic(k) else k[axis]
        ci = 0.0 if _isotropic(c) else c[axis]
        if ki == 0.0 and ci == 0.0:
            continue
        gear = [0.0] * 6
        gear[axis] = 1.0
        actuators.append(
            f'    <general name="{jn}_{"xyz"[axis]}" joint="{jn}" gear="{_vec(gear)}" '
            f'gaintype="fixed" gainprm="0" biastype="affine" '
            f'biasprm="0 {_num(-ki) if ki else 0} {_num(-ci) if ci else 0}"/>')
    return [f'<joint name="{jn}" type="ball" pos="0 0 0"{attrs}/>']


def mjcf_text(urdf_path: str | Path, pivots: dict[str, _Pivot], name: str, timestep: float,
              pivot: str = "auto") -> str:
    """MJCF for a URDF already validated by :func:`slosh_pin.urdf.load_urdf`, with the pivot
    parameters ``pivots`` (joint name -> stiffness, damping triples, SI), RK4 at ``timestep`` s and
    pivot representation ``pivot`` (:data:`PIVOTS`, see the module doc)."""
    if pivot not in PIVOTS:
        raise SloshModelError(f"pivot={pivot!r}: choose one of {', '.join(PIVOTS)}")
    source = str(urdf_path)
    root = ET.parse(urdf_path).getroot()
    links = {ln.get("name"): ln for ln in root.findall("link")}
    children: dict[str, list] = {}
    child_links = set()
    for j in root.findall("joint"):
        children.setdefault(j.find("parent").get("link"), []).append(j)
        child_links.add(j.find("child").get("link"))
    root_link = next(ln for ln in links if ln not in child_links)

    actuators: list[str] = []
    body_lines: list[str] = []

    def body(link_name: str, depth: int, moving: bool):
        pad = "  " * depth
        for j in children.get(link_name, []):
            jn, child = j.get("name"), j.find("child").get("link")
            origin = j.find("origin")
            xyz = _floats(None if origin is None else origin.get("xyz"), 3, [0, 0, 0])
            rpy = _floats(None if origin is None else origin.get("rpy"), 3, [0, 0, 0])
            body_lines.append(f'{pad}<body name="{child}" pos="{_vec(xyz)}" '
                              f'quat="{_vec(matrix_quat(rpy_matrix(rpy)))}">')
            child_moving = moving
            if j.get("type") == "floating":
                child_moving = True
                pv = pivots[jn]
                body_lines.extend(pad + "  " + x for x in _pivot_joints(jn, pv, pivot, actuators))
            inert = _inertial_xml(links[child], source, child_moving)
            if inert:
                body_lines.append(f"{pad}  {inert}")
            body(child, depth + 1, child_moving)
            body_lines.append(f"{pad}</body>")

    body(root_link, 3, True)
    return _document(name, source, timestep, root_link, _inertial_xml(links[root_link], source, True),
                     body_lines, actuators)


def _document(name: str, source: str, timestep: float, root_link: str, root_inertial: str,
              body_lines: list[str], actuators: list[str]) -> str:
    """The MJCF document around the root body's children (``body_lines``) and the ``actuators``."""
    out = [f'<mujoco model="{name}">',
           f"  <!-- generated by slosh_pin.crosscheck.mjcf from {Path(source).name}; SI units -->",
           '  <compiler angle="radian" inertiafromgeom="false" balanceinertia="false"/>',
           f'  <option timestep="{_num(timestep)}" integrator="RK4" gravity="0 0 0" density="0" '
           'viscosity="0">',
           '    <flag contact="disable" constraint="disable" energy="enable"/>',
           "  </option>",
           "  <worldbody>",
           f'    <body name="{root_link}" pos="0 0 0" quat="1 0 0 0">',
           '      <freejoint name="root"/>',
           f"      {root_inertial}",
           *body_lines,
           "    </body>",
           "  </worldbody>"]
    if actuators:
        out += ["  <actuator>", *actuators, "  </actuator>"]
    out.append("</mujoco>")
    return "\n".join(out) + "\n"


def to_mjcf(stack, timestep: float = 2e-3, pivot: str = "auto") -> str:
    """MJCF text of ``stack``: a :class:`~slosh_pin.urdf.SloshModel`, a URDF path or a bundled model name.

    For a SloshModel the geometry comes from its source URDF and the pivot stiffness/damping from the
    model itself (so :meth:`SloshModel.with_params` overrides are honoured). ``timestep``: MuJoCo RK4
    step (s). ``pivot``: "auto" (ball joint for isotropic stiffness, else a hinge chain), "ball" or
    "hinges" (module doc).
    """
    if isinstance(stack, SloshModel):
        sm = stack
    else:
        p = resolve(stack)
        sm = load_urdf(p, name=p.stem)
    if not (math.isfinite(timestep) and timestep > 0):
        raise SloshModelError(f"{sm.source}: timestep={timestep!r}: must be finite and > 0 s")
    pivots = {j.name: _Pivot(tuple(j.stiffness), tuple(j.damping)) for j in sm.slosh}
    return mjcf_text(sm.source, pivots, sm.name, timestep, pivot)


# --- MuJoCo side (imports mujoco inside the functions) -------------------------------------------

def compile_model(stack, timestep: float = 2e-3, pivot: str = "auto"):
    """A ``mujoco.MjModel`` of ``stack`` (as :func:`to_mjcf`)."""
    import mujoco  # (the crosscheck extra, imported only where MuJoCo runs: the converter works without)
    text = to_mjcf(stack, timestep, pivot)
    try:
        return mujoco.MjModel.from_xml_string(text)
    except ValueError as e:  # keep MuJoCo's words, but as our error
        raise SloshModelError(f"{getattr(stack, 'source', stack)}: MuJoCo rejected the MJCF: {e}") from None


def mass_properties(m) -> StackAxes:
    """Whole-stack mass properties from MuJoCo's own bodies at qpos0 (independent of Pinocchio), in
    the same plain container as :func:`slosh_pin.spin.stack_axes` (root-body = world frame)."""
    import mujoco  # (the crosscheck extra, imported only where MuJoCo runs: the converter works without)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    com = d.subtree_com[1].copy()
    inertia = np.zeros((3, 3))
    for b in range(1, m.nbody):
        r = d.xipos[b] - com
        rot = d.ximat[b].reshape(3, 3)
        inertia += rot @ np.diag(m.body_inertia[b]) @ rot.T + m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    moments, axes = np.linalg.eigh(inertia)
    spin_index = int(np.argmax(np.abs(axes[2, :])))
    if axes[2, spin_index] < 0:
        axes[:, spin_index] *= -1
    return StackAxes(float(m.body_subtreemass[1]), com, inertia, moments, axes, spin_index)


def initial_state(m, *, w: float, nutation_deg: float = 1.0, axes: StackAxes | None = None):
    """(qpos, qvel): rest pose spinning at ``w`` rad/s about the spin axis through the CM, plus a
    transverse rate for an initial nutation of ``nutation_deg``: tan(theta) = I_t w_t / (I_s w).

    MuJoCo's free joint: qvel[0:3] is the world-frame velocity of the body origin, qvel[3:6] the
    body-frame angular velocity; with the CM at rest the origin moves at -omega x com.
    """
    axes = axes or mass_properties(m)
    i_s = float(axes.spin @ axes.inertia @ axes.spin)
    i_t = float(axes.transverse @ axes.inertia @ axes.transverse)
    w_t = i_s * w * math.tan(math.radians(nutation_deg)) / i_t
    omega = w * axes.spin + w_t * axes.transverse
    qpos = m.qpos0.copy()
    qvel = np.zeros(m.nv)
    qvel[0:3] = -np.cross(omega, axes.com)
    qvel[3:6] = omega
    return qpos, qvel


def nutation_and_momentum(m, d, spin_body: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(nutation angle rad, angular momentum about the system CM N m s, linear momentum kg m/s), world.

    Needs ``d`` forwarded (``mj_forward``). ``mj_subtreeVel`` fills ``subtree_angmom`` (about each
    subtree's CM, world frame) and ``subtree_linvel`` (CM velocity); body 1, the root, is the whole
    stack. The spin axis is body-fixed: world = xmat[root] @ spin_body.
    """
    import mujoco  # (the crosscheck extra, imported only where MuJoCo runs: the converter works without)
    mujoco.mj_subtreeVel(m, d)
    h = d.subtree_angmom[1].copy()
    p = d.subtree_linvel[1] * m.body_subtreemass[1]
    a = d.xmat[1].reshape(3, 3) @ spin_body
    return nutation_angle(h, a), h, p


@dataclass
class MjHistory:
    """A MuJoCo run sampled like :class:`slosh_pin.history.History`: t (s), nutation (rad), energy (J,
    kinetic + MuJoCo's potential), momentum (N m s, about the CM, world), linear_momentum (kg m/s),
    qpos/qvel (MuJoCo's, quaternions w-first), dt (s), steps (RK4 steps taken)."""
    t: np.ndarray
    nutation: np.ndarray
    energy: np.ndarray
    momentum: np.ndarray
    linear_momentum: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    dt: float
    steps: int


def simulate(stack, rpm: float = 60.0, nutation_deg: float = 1.0, duration: float = 300.0,
             dt: float = 2e-3, samples_per_spin: float = 8.0, stop_growth: float | None = 10.0,
             qpos0=None, qvel0=None, mj_model=None, pivot: str = "auto") -> MjHistory:
    """Free spin in MuJoCo (RK4, step ``dt`` s) from a ``nutation_deg`` nutation at ``rpm``.

    Mirrors :func:`slosh_pin.simulate.simulate`: same recording rate and early stop. ``mj_model``: a
    compiled model to reuse (its timestep is overwritten with ``dt``).
    """
    import mujoco  # (the crosscheck extra, imported only where MuJoCo runs: the converter works without)
    w = rpm_to_rad_s(rpm)
    m = compile_model(stack, dt, pivot) if mj_model is None else mj_model
    m.opt.timestep = dt
    axes = mass_properties(m)
    d = mujoco.MjData(m)
    q0, v0 = initial_state(m, w=w, nutation_deg=nutation_deg, axes=axes)
    d.qpos[:] = q0 if qpos0 is None else qpos0
    d.qvel[:] = v0 if qvel0 is None else qvel0
    n_steps = int(math.ceil(duration / dt - 1e-9))
    every = max(1, int(round(2 * math.pi / w / samples_per_spin / dt)))
    # history preallocated (its size is known): memory is the history itself, no per-sample objects
    n_rec = -(-n_steps // every) + 1
    t_, nut_, e_ = np.empty(n_rec), np.empty(n_rec), np.empty(n_rec)
    h_, p_ = np.empty((n_rec, 3)), np.empty((n_rec, 3))
    q_, v_ = np.empty((n_rec, m.nq)), np.empty((n_rec, m.nv))
    spin_body = axes.spin

    def record(i, t):
        mujoco.mj_forward(m, d)
        nut_[i], h_[i], p_[i] = nutation_and_momentum(m, d, spin_body)
        t_[i], e_[i] = t, d.energy[0] + d.energy[1]
        q_[i], v_[i] = d.qpos, d.qvel

    record(0, 0.0)
    i, k = 0, 0
    while k < n_steps:
        n = min(every, n_steps - k)
        mujoco.mj_step(m, d, nstep=n)
        k += n
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            raise SloshModelError(f"MuJoCo simulation diverged (non-finite state) at t = {k * dt:.6g} s")
        i += 1
        record(i, k * dt)
        if stop_growth and nut_[0] > 0:
            ratio = nut_[i] / nut_[0]
            if ratio > stop_growth or ratio < 1.0 / stop_growth:
                break
    n = i + 1  # views: an early stop keeps the (bounded) preallocated buffers
    return MjHistory(t_[:n], nut_[:n], e_[:n], h_[:n], p_[:n], q_[:n], v_[:n], dt, k)


def time_constant(stack, rpm: float = 60.0, duration: float = 300.0, dt: float = 2e-3,
                  nutation_deg: float = 1.0, **options) -> tuple[Fit, MjHistory]:
    """MuJoCo's nutation time constant: simulate, then :func:`slosh_pin.fit.fit_time_constant` (the
    same log-fit as slosh_pin, skipping the first 10%)."""
    hist = simulate(stack, rpm, nutation_deg=nutation_deg, duration=duration, dt=dt, **options)
    return fit_time_constant(hist.t, hist.nutation), hist


def xyz_angles(rot: np.ndarray) -> np.ndarray:
    """Angles (a, b, g) rad of R = Rx(a) Ry(b) Rz(g), the "hinges" pivot's qpos (|b| < pi/2)."""
    return np.array([math.atan2(-rot[1, 2], rot[2, 2]),
                     math.atan2(rot[0, 2], math.hypot(rot[1, 2], rot[2, 2])),
                     math.atan2(-rot[0, 1], rot[0, 0])])


def _pivot_dofs(m, joint: str) -> tuple[str, int, int]:
    """(kind "ball"|"hinges", qpos address, dof address) of slosh pivot ``joint`` in MuJoCo model m."""
    import mujoco  # (the crosscheck extra, imported only where MuJoCo runs: the converter works without)
    jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint)
    if jid >= 0:
        return "ball", int(m.jnt_qposadr[jid]), int(m.jnt_dofadr[jid])
    jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint + "_x")
    if jid < 0:
        raise SloshModelError(f"MuJoCo model has no pivot {joint!r}")
    return "hinges", int(m.jnt_qposadr[jid]), int(m.jnt_dofadr[jid])


def state_from_pinocchio(m, sm, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo (qpos, qvel) of the slosh_pin state (q, v) of ``sm``: quaternions (x,y,z,w) ->
    (w,x,y,z); free-flyer linear velocity root frame -> world; pivot rates are child-frame in both
    engines (ball), or hinge-angle rates J^-1 omega (hinges)."""
    qpos, qvel = m.qpos0.copy(), np.zeros(m.nv)
    rot = joint_rotation(q, ROOT_QUATERNION.start)
    x, y, z, w = q[ROOT_QUATERNION]
    qpos[0:3] = q[ROOT_POSITION]
    qpos[3:7] = [w, x, y, z]
    qvel[0:3] = rot @ v[ROOT_LINEAR]
    qvel[3:6] = v[ROOT_ANGULAR]
    for j in sm.slosh:
        kind, qa, da = _pivot_dofs(m, j.name)
        qj = q[j.q_slice]
        om = v[j.v_slice]
        if kind == "ball":
            qpos[qa:qa + 4] = [qj[3], qj[0], qj[1], qj[2]]
            qvel[da:da + 3] = om
        else:
            ang = xyz_angles(joint_rotation(q, j.idx_q))
            qpos[qa:qa + 3] = ang
            qvel[da:da + 3] = np.linalg.solve(euler_rate_matrix(ang), om)
    return qpos, qvel


def physical_state(m, d, joints) -> dict:
    """Engine-neutral state of a forwarded MuJoCo run: root rotation (world) and body rate (root frame),
    and per slosh pivot its rotation relative to its parent (pivot frame) and relative rate (child
    frame). Compare with :func:`physical_state_pinocchio`."""
    out = {"root": (d.xmat[1].reshape(3, 3).copy(), d.qvel[3:6].copy())}
    for jn in joints:
        kind, qa, da = _pivot_dofs(m, jn)
        if kind == "ball":
            w_, x, y, z = d.qpos[qa:qa + 4]
            rot = joint_rotation(np.array([x, y, z, w_]), 0)
            om = d.qvel[da:da + 3].copy()
        else:
            ang = d.qpos[qa:qa + 3]
            c = [math.cos(a) for a in ang]
            s = [math.sin(a) for a in ang]
            rx = np.array([[1, 0, 0], [0, c[0], -s[0]], [0, s[0], c[0]]])
            ry = np.array([[c[1], 0, s[1]], [0, 1, 0], [-s[1], 0, c[1]]])
            rz = np.array([[c[2], -s[2], 0], [s[2], c[2], 0], [0, 0, 1]])
            rot = rx @ ry @ rz
            om = euler_rate_matrix(ang) @ d.qvel[da:da + 3]
        out[jn] = (rot, om)
    return out


def physical_state_pinocchio(sm, q: np.ndarray, v: np.ndarray) -> dict:
    """The same engine-neutral state as :func:`physical_state`, of a slosh_pin state (q, v)."""
    out = {"root": (joint_rotation(q, ROOT_QUATERNION.start), v[ROOT_ANGULAR].copy())}
    for j in sm.slosh:
        out[j.name] = (joint_rotation(q, j.idx_q), v[j.v_slice].copy())
    return out


def state_error(a: dict, b: dict, *, w: float) -> float:
    """Max over the root and every pivot of the rotation error angle (rad) and rate error / w."""
    err = 0.0
    for key, (ra, oa) in a.items():
        rb, ob = b[key]
        rel = ra.T @ rb
        skew = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
        ang = math.atan2(0.5 * np.linalg.norm(skew), 0.5 * (np.trace(rel) - 1.0))  # precise when small
        err = max(err, ang, float(np.linalg.norm(oa - ob)) / w)
    return err
