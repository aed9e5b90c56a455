"""The paper's spacecraft (London 2001): Triana and FUSE as published, and the bundled models written
from them with the generic URDF writer :mod:`slosh_pin.builder`.

``python -m slosh_pin.stacks [DIR]`` rewrites the bundled models (default: the package's ``urdf/``).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from .builder import (Pendulum, RigidPart, Slug, box_visual, core_for_totals, cylinder_visual,
                       sphere_visual, write_urdf)
from .flatley import flatley_damping, slug_inertia_from_tau
from .tank import slug_inertia
from .units import rpm_to_rad_s

# --- The paper's numbers, SI -------------------------------------------------------------------------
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


def triana_visuals(core: str) -> str:
    """GUS + STAR-48 SRM + observatory as simple shapes at plausible heights (display only)."""
    # a thin panel on the observatory: not axisymmetric, so the spin itself is visible in meshcat
    panel = box_visual((0.8, 0.04, 0.6), (1.2, 0, 1.45), "0.15 0.2 0.55 1", "panel")
    return (panel + cylinder_visual(0.62, 0.30, 0.15, "0.55 0.55 0.6 1", "gus")        # GUS adapter at SEP
            + cylinder_visual(0.62, 1.25, 0.78, "0.35 0.35 0.38 1", "srm")      # STAR-48 SRM
            + cylinder_visual(0.80, 0.90, 1.45, "0.85 0.72 0.25 1", "observatory"))     # Triana observatory bus


TRIANA_COMMENT = """Triana stack (Observatory + GUS + STAR-48), London 2001, "A fully coupled multi-rigid-body
fuel slosh dynamics model applied to the Triana stack". Written by slosh_pin.stacks; do not edit.
Frame: SAS, origin at the separation plane (SEP) on the SRM centreline, z along the spin axis.
 stack mass 2989 kg; principal inertia about the system CM: IT = 1843.5195, Ispin = 575.4170 kg m^2
 system CM 0.55613 m from SEP; tank centre 1.47617 m from SEP (section "A Pendulum Slosh Model")
 propellant 145 kg hydrazine, 28-inch (0.3556 m radius) spherical tank, fill 0.689"""


def triana_pendulum(pendulum_transverse: float = 0.0, pendulum_spin: float | None = None,
                    pivot_above: bool = False) -> str:
    """The bundled Triana pendulum model; the keyword arguments give the variants of the sensitivity
    study in docs/validation.md (defaults: the paper's literal reading).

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
           "pendulum": sphere_visual(0.06, (0, 0, -TRIANA_L2), "0.2 0.5 0.95 1", "bob"),
           "fixed_propellant": sphere_visual(TRIANA_TANK_RADIUS, (0, 0, TRIANA_H0), "0.8 0.85 0.9 0.35", "tank")}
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
           "slug": sphere_visual(TRIANA_TANK_RADIUS, (0, 0, 0), "0.2 0.5 0.95 0.6", "slug")}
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
Written by slosh_pin.stacks; do not edit. Origin at the system CM, z along spin.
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
