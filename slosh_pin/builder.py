"""Write URDF in the slosh_pin convention from physical parameters, and generate the bundled models.

All positions are in the root (core) link frame, metres; masses kg; inertias kg m^2 about the part's
own CM with axes parallel to the root frame; stiffness N m/rad and damping N m s/rad about the pivot's
x, y, z (pivot frames are parallel to the root frame).

``python -m slosh_pin.builder [DIR]`` rewrites the bundled models (default: the package's ``urdf/``).
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .flatley import flatley_damping, slug_inertia_from_tau
from .tank import slug_inertia
from .units import rpm_to_rad_s


@dataclass(frozen=True)
class RigidPart:
    """A rigid mass: CM position (m, root frame) and inertia about its CM (kg m^2)."""
    name: str
    mass: float
    com: tuple
    inertia: tuple  # 3x3 nested tuple or 3 principal moments (diagonal)
    visual: str = ""


@dataclass(frozen=True)
class Pendulum:
    """A slosh pendulum: pivot position, pivot-to-CM vector, mass, inertia about its CM."""
    joint: str
    link: str
    pivot: tuple
    arm: tuple
    mass: float
    inertia: tuple
    stiffness: tuple
    damping: tuple


@dataclass(frozen=True)
class Slug:
    """A spherical slug: centre (= pivot = CM), mass and isotropic inertia I_ss."""
    joint: str
    link: str
    centre: tuple
    mass: float
    i_ss: float
    damping: float
    stiffness: float = 0.0


def _mat(inertia) -> np.ndarray:
    a = np.asarray(inertia, dtype=float)
    return np.diag(a) if a.shape == (3,) else a


def _shift(mass: float, d: np.ndarray) -> np.ndarray:
    """Parallel-axis term m (|d|^2 1 - d d^T)."""
    return mass * (d @ d * np.eye(3) - np.outer(d, d))


def parts_of(tanks) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(mass, CM, inertia about CM) of every tank body at its neutral pose."""
    out = []
    for t in tanks:
        if isinstance(t, Pendulum):
            out.append((t.mass, np.add(t.pivot, t.arm), _mat(t.inertia)))
        elif isinstance(t, Slug):
            out.append((t.mass, np.asarray(t.centre, float), t.i_ss * np.eye(3)))
        else:
            out.append((t.mass, np.asarray(t.com, float), _mat(t.inertia)))
    return out


def core_for_totals(name: str, total_mass: float, cm, inertia_cm, tanks, visual: str = "") -> RigidPart:
    """The core body that makes the whole stack at rest have the given mass, CM and inertia about CM."""
    cm = np.asarray(cm, float)
    parts = parts_of(tanks)
    m1 = total_mass - sum(m for m, _, _ in parts)
    c1 = (total_mass * cm - sum(m * c for m, c, _ in parts)) / m1
    i_sys = _mat(inertia_cm) - sum(i + _shift(m, c - cm) for m, c, i in parts)
    i1 = i_sys - _shift(m1, c1 - cm)
    return RigidPart(name, m1, tuple(c1), tuple(map(tuple, i1)), visual)


def _num(x: float) -> str:
    return f"{float(x):.12g}"


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


def _inertial(mass, com, inertia) -> str:
    i = _mat(inertia)
    return (f'    <inertial>\n      <origin xyz="{_vec(com)}" rpy="0 0 0"/>\n'
            f'      <mass value="{_num(mass)}"/>\n'
            f'      <inertia ixx="{_num(i[0, 0])}" ixy="{_num(i[0, 1])}" ixz="{_num(i[0, 2])}" '
            f'iyy="{_num(i[1, 1])}" iyz="{_num(i[1, 2])}" izz="{_num(i[2, 2])}"/>\n    </inertial>\n')


def _triple_attr(v) -> str:
    a = np.atleast_1d(np.asarray(v, float))
    return _vec(a) if a.size == 3 else _num(a[0])


def write_urdf(name: str, core: RigidPart, tanks, comment: str = "", visuals: dict | None = None) -> str:
    """URDF text for a core body carrying pendulums, slugs and fixed masses (RigidPart in ``tanks``)."""
    visuals = visuals or {}
    out = ['<?xml version="1.0"?>\n']
    if comment:
        out.append("<!--\n" + comment.strip("\n") + "\n-->\n")
    out.append(f'<robot name="{name}">\n')
    out.append(f'  <link name="{core.name}">\n' + _inertial(core.mass, core.com, core.inertia)
               + visuals.get(core.name, "") + "  </link>\n")
    for t in tanks:
        if isinstance(t, RigidPart):
            out.append(f'  <link name="{t.name}">\n' + _inertial(t.mass, (0, 0, 0), t.inertia)
                       + visuals.get(t.name, "") + "  </link>\n")
            out.append(f'  <joint name="{t.name}_mount" type="fixed">\n    <parent link="{core.name}"/>\n'
                       f'    <child link="{t.name}"/>\n    <origin xyz="{_vec(t.com)}" rpy="0 0 0"/>\n'
                       "  </joint>\n")
            continue
        if isinstance(t, Pendulum):
            pivot, com, inertia, kind = t.pivot, t.arm, t.inertia, "pendulum"
        else:
            pivot, com, inertia, kind = t.centre, (0, 0, 0), (t.i_ss,) * 3, "slug"
        out.append(f'  <link name="{t.link}">\n' + _inertial(t.mass, com, inertia)
                   + visuals.get(t.link, "") + "  </link>\n")
        out.append(f'  <joint name="{t.joint}" type="floating">\n    <parent link="{core.name}"/>\n'
                   f'    <child link="{t.link}"/>\n    <origin xyz="{_vec(pivot)}" rpy="0 0 0"/>\n'
                   "  </joint>\n")
        out.append(f'  <slosh joint="{t.joint}" model="{kind}" stiffness="{_triple_attr(t.stiffness)}" '
                   f'damping="{_triple_attr(t.damping)}"/>\n')
    out.append("</robot>\n")
    return "".join(out)


# --- The paper's numbers (London 2001), SI ---------------------------------------------------------
TRIANA_MASS = 2989.0                      # kg, stack on ejection ("Triana Spacecraft")
TRIANA_IT = 1843.5195                     # kg m^2, transverse, about system CM
TRIANA_ISPIN = 575.4170                   # kg m^2, spin (z), about system CM
TRIANA_CM_Z = 0.55613                     # m from SEP ("core body reference ... 0.55613 m from SEP")
TRIANA_TANK_Z = 1.47617                   # m from SEP ("center of the tank is 1.47617 m from SEP")
TRIANA_PROPELLANT = 145.0                 # kg hydrazine
TRIANA_TANK_RADIUS = 0.3556               # m (28-inch diameter tank)
TRIANA_L2, TRIANA_M2, TRIANA_M3 = 0.1126, 49.44, 95.56  # m, kg, kg
TRIANA_IO = 1.0281                        # kg m^2, fixed-mass equivalent inertia
TRIANA_H1, TRIANA_H0 = 0.06854, 0.29847   # m below the tank centre: pivot, fixed mass
TRIANA_K, TRIANA_C = 54.74, 4.569         # N m/rad, N m s/rad (diaphragm PMD, Ref. 5)
FUSE = {  # Table 2: (I_spin, I_T) kg m^2 and Houghton's time constants at 60 rpm
    "fuse_prefire": (885.0, 4602.0, 2126.0),
    "fuse_burnout": (546.0, 2096.0, 1058.0),
    "fuse_separation": (500.0, 1450.0, 826.0),
}


def fuse_slug_inertia() -> float:
    """FUSE's I_ss (kg m^2): the paper omits it; invert tau_min on Houghton's three time constants
    at 60 rpm and take their mean (they agree to 0.04%)."""
    w = rpm_to_rad_s(60.0)
    return float(np.mean([slug_inertia_from_tau(tau, isp, it, w) for isp, it, tau in FUSE.values()]))


def _cyl(radius, length, z, rgba, name) -> str:
    return (f'    <visual>\n      <origin xyz="0 0 {_num(z)}" rpy="0 0 0"/>\n      <geometry><cylinder '
            f'radius="{_num(radius)}" length="{_num(length)}"/></geometry>\n'
            f'      <material name="{name}"><color rgba="{rgba}"/></material>\n'
            '    </visual>\n')


def _sphere(radius, xyz, rgba, name) -> str:
    return (f'    <visual>\n      <origin xyz="{_vec(xyz)}" rpy="0 0 0"/>\n      <geometry><sphere '
            f'radius="{_num(radius)}"/></geometry>\n'
            f'      <material name="{name}"><color rgba="{rgba}"/></material>\n    </visual>\n')


def triana_visuals(core: str) -> str:
    """GUS + STAR-48 SRM + observatory as simple shapes at plausible heights (display only)."""
    # a thin panel on the observatory: not axisymmetric, so the spin itself is visible in meshcat
    panel = ('    <visual>\n      <origin xyz="1.2 0 1.45" rpy="0 0 0"/>\n      <geometry><box size="0.8 0.04 0.6"/>'
             '</geometry>\n      <material name="panel"><color rgba="0.15 0.2 0.55 1"/></material>\n    </visual>\n')
    return (panel + _cyl(0.62, 0.30, 0.15, "0.55 0.55 0.6 1", "gus")        # GUS adapter at SEP
            + _cyl(0.62, 1.25, 0.78, "0.35 0.35 0.38 1", "srm")      # STAR-48 SRM
            + _cyl(0.80, 0.90, 1.45, "0.85 0.72 0.25 1", "observatory"))     # Triana observatory bus


TRIANA_COMMENT = """Triana stack (Observatory + GUS + STAR-48), London 2001, "A fully coupled multi-rigid-body
fuel slosh dynamics model applied to the Triana stack". Written by slosh_pin.builder; do not edit.
Frame: SAS, origin at the separation plane (SEP) on the SRM centreline, z along the spin axis.
 stack mass 2989 kg; principal inertia about the system CM: IT = 1843.5195, Ispin = 575.4170 kg m^2
 system CM 0.55613 m from SEP; tank centre 1.47617 m from SEP (section "A Pendulum Slosh Model")
 propellant 145 kg hydrazine, 28-inch (0.3556 m radius) spherical tank, fill 0.689"""


def triana_pendulum(pendulum_transverse: float = 0.0, pendulum_spin: float | None = None,
                    pivot_above: bool = False) -> str:
    """The bundled Triana pendulum model; the keyword arguments give the variants of the README's
    sensitivity study (defaults: the paper's literal reading).

    pendulum_transverse: the pendulum's transverse moments about its CM (kg m^2, paper: 0);
    pendulum_spin: its moment about z (kg m^2, default Io m2 / 145);
    pivot_above: pivot h1 above the tank centre instead of below (the bob still hangs toward SEP).
    """
    tank_z = TRIANA_TANK_Z
    share = TRIANA_IO / TRIANA_PROPELLANT
    spin = share * TRIANA_M2 if pendulum_spin is None else pendulum_spin
    pivot_z = tank_z + TRIANA_H1 if pivot_above else tank_z - TRIANA_H1
    pend = Pendulum("tank_pivot", "pendulum", (0, 0, pivot_z), (0, 0, -TRIANA_L2), TRIANA_M2,
                    (pendulum_transverse, pendulum_transverse, spin), (TRIANA_K, TRIANA_K, 0.0),
                    (TRIANA_C,) * 3)
    fixed = RigidPart("fixed_propellant", TRIANA_M3, (0, 0, tank_z - TRIANA_H0),
                      (TRIANA_IO, TRIANA_IO, share * TRIANA_M3))
    tanks = [pend, fixed]
    core = core_for_totals("core", TRIANA_MASS, (0, 0, TRIANA_CM_Z),
                           (TRIANA_IT, TRIANA_IT, TRIANA_ISPIN), tanks)
    comment = TRIANA_COMMENT + """
3-DOF pendulum (Ref. 5 fits evaluated at fill 0.689):
 pivot h1 = 0.06854 m below the tank centre (toward SEP); L2 = 0.1126 m, bob hanging toward SEP
 m2 = 49.44 kg pendulum, m3 = 95.56 kg fixed at h0 = 0.29847 m below the tank centre
 Io = 1.0281 kg m^2: fixed-mass transverse moments; Io about z split by mass: pendulum 49.44/145 Io,
 fixed 95.56/145 Io; pendulum transverse moments 0 (point mass, the paper's literal reading)
 pivot stiffness 54.74 N m/rad about x, y and 0 about the swirl axis z; damping 4.569 N m s/rad
Core body: whatever makes the whole stack at rest match the totals (slosh_pin.builder.core_for_totals)."""
    vis = {"core": triana_visuals("core"),
           "pendulum": _sphere(0.06, (0, 0, -TRIANA_L2), "0.2 0.5 0.95 1", "bob"),
           "fixed_propellant": _sphere(TRIANA_TANK_RADIUS, (0, 0, TRIANA_H0), "0.8 0.85 0.9 0.35", "tank")}
    return write_urdf("triana_pendulum", core, tanks, comment, vis)


def triana_slug() -> str:
    i_ss = slug_inertia(TRIANA_PROPELLANT, TRIANA_TANK_RADIUS)
    c_f = flatley_damping(i_ss, TRIANA_ISPIN, TRIANA_IT, rpm_to_rad_s(60.0))
    slug = Slug("slug_pivot", "slug", (0, 0, TRIANA_CM_Z), TRIANA_PROPELLANT, i_ss, c_f)
    core = core_for_totals("core", TRIANA_MASS, (0, 0, TRIANA_CM_Z),
                           (TRIANA_IT, TRIANA_IT, TRIANA_ISPIN), [slug])
    comment = TRIANA_COMMENT + f"""
Spherical slug at the system CM (section "Maximum Dissipation Spherical Slug Model"):
 Iss = (2/5)(145 kg)(0.3556 m)^2 = {i_ss:.4f} kg m^2
 damping = Flatley's c_F = Iss Ispin w / IT at 60 rpm = {c_f:.4f} N m s/rad (Table 1: 14.3836)"""
    vis = {"core": triana_visuals("core"),
           "slug": _sphere(TRIANA_TANK_RADIUS, (0, 0, 0), "0.2 0.5 0.95 0.6", "slug")}
    return write_urdf("triana_slug", core, [slug], comment, vis)


FUSE_MASS = 1000.0   # kg: not in the paper; with the slug at the CM it does not enter the rotation
FUSE_SLUG_MASS = 10.0  # kg: likewise; only I_ss matters


def fuse(name: str) -> str:
    i_spin, i_t, tau_h = FUSE[name]
    i_ss = fuse_slug_inertia()
    c_f = flatley_damping(i_ss, i_spin, i_t, rpm_to_rad_s(60.0))
    slug = Slug("slug_pivot", "slug", (0, 0, 0), FUSE_SLUG_MASS, i_ss, c_f)
    core = core_for_totals("core", FUSE_MASS, (0, 0, 0), (i_t, i_t, i_spin), [slug])
    comment = f"""FUSE spacecraft, {name.split('_')[1]}: spherical-slug model, London 2001 Table 2 (60 rpm).
Written by slosh_pin.builder; do not edit. Origin at the system CM, z along spin.
 Ispin = {i_spin:g}, IT = {i_t:g} kg m^2 (Table 2); Houghton's time constant {tau_h:g} s
 Iss = {i_ss:.5f} kg m^2: NOT given in the paper; derived by inverting Flatley's
   tau_min = 2 IT^2/(Iss w (IT - Ispin)) on Houghton's three time constants (mean; they agree to 0.04%)
 damping = c_F = Iss Ispin w / IT at 60 rpm = {c_f:.5f} N m s/rad
 stack mass {FUSE_MASS:g} kg and slug mass {FUSE_SLUG_MASS:g} kg are placeholders (not in the paper): with the
   slug at the system CM they do not enter the rotational dynamics."""
    return write_urdf(name, core, [slug], comment)


BUNDLED = {
    "triana_pendulum": triana_pendulum,
    "triana_slug": triana_slug,
    "fuse_prefire": lambda: fuse("fuse_prefire"),
    "fuse_burnout": lambda: fuse("fuse_burnout"),
    "fuse_separation": lambda: fuse("fuse_separation"),
}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else Path(__file__).resolve().parent.parent / "urdf"
    for name, make in BUNDLED.items():
        (out / f"{name}.urdf").write_text(make())
        print(out / f"{name}.urdf")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
