"""Write URDF in the slosh_pin convention from physical parameters: a core body carrying pendulums,
slugs and fixed masses, and simple visual shapes. Generic: the paper's spacecraft are in
:mod:`slosh_pin.paper.stacks`.

All positions are in the root (core) link frame, metres; masses kg; inertias kg m^2 about the part's
own CM with axes parallel to the root frame; stiffness N m/rad and damping N m s/rad about the pivot's
x, y, z (pivot frames are parallel to the root frame).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np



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


def visual(xyz, geometry: str, rgba: str, name: str) -> str:
    """A <visual> element: ``geometry`` (URDF geometry XML) centred at xyz (m, link frame), colour rgba."""
    return (f'    <visual>\n      <origin xyz="{_vec(xyz)}" rpy="0 0 0"/>\n      <geometry>{geometry}</geometry>\n'
            f'      <material name="{name}"><color rgba="{rgba}"/></material>\n    </visual>\n')


def cylinder_visual(radius, length, z, rgba, name) -> str:
    """A cylinder along z, centred at height z (m)."""
    return visual((0, 0, z), f'<cylinder radius="{_num(radius)}" length="{_num(length)}"/>', rgba, name)


def sphere_visual(radius, xyz, rgba, name) -> str:
    """A sphere of the given radius (m) centred at xyz."""
    return visual(xyz, f'<sphere radius="{_num(radius)}"/>', rgba, name)


def box_visual(size, xyz, rgba, name) -> str:
    """A box of the given edge lengths (m) centred at xyz."""
    return visual(xyz, f'<box size="{_vec(size)}"/>', rgba, name)
