"""What the viewer shows, as numbers: body poses and overlay vectors at sampled instants of a History.

No meshcat here: this module turns a :class:`slosh_pin.History` into display frames with Pinocchio
(``forwardKinematics`` + ``updateGeometryPlacements``), so the tests can compare them with the
simulation states directly. Units: m, rad, s; world frame = Pinocchio's world (the root link's frame at
t = 0, origin at the URDF root origin).

Overlays:

* angular momentum about the system CM (``History.momentum``), drawn from the CM: inertially fixed;
* the body spin axis (``History.spin_axis``, root frame) through the system CM: fixed in the body;
* the trace of the spin-axis tip: the cone it sweeps around the momentum vector.

``exaggerate`` N magnifies small angles for display only: the whole stack is turned about its CM, in the
plane of (momentum, spin axis), so that the displayed nutation angle is N times the true one (the spin
phase is untouched), and each pendulum's swing (angle of its arm from the neutral arm direction in the
pivot frame) is magnified N times, its twist about the arm left true. Slugs are shown true.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import SloshModelError
from ..history import History
from ..spin import stack_axes
from ..urdf import SloshModel
from .meshes import check_geometry

#: Colours (rgba) of the default visuals and overlays.
CORE_RGBA = (0.62, 0.64, 0.70, 1.0)
TANK_RGBA = (0.80, 0.85, 0.90, 0.30)
SLOSH_RGBA = (0.20, 0.50, 0.95, 0.85)
ARM_RGBA = (0.15, 0.30, 0.80, 1.0)
MARKER_RGBA = (0.08, 0.08, 0.10, 1.0)

#: Opacity of the core's visuals (None: as in the URDF): the slosh bodies inside must stay visible.
CORE_OPACITY = 0.45

#: Largest distance from the CM (m) of anything drawn: beyond it a size has overflowed or is a typo.
MAX_DRAWN_M = 1e4

#: Largest displayed nutation angle an exaggeration may produce (deg): beyond it the picture is no
#: longer a magnified small angle.
MAX_DISPLAY_NUTATION_DEG = 80.0


def _shape_extent(geom) -> tuple[float, float]:
    """(radial, axial half-size) of a coal primitive in its own frame, m (a bound for meshes)."""
    import coal  # (Pinocchio's collision library, optional: only the viewer's shapes need it)
    if isinstance(geom, coal.Sphere):
        return geom.radius, geom.radius
    if isinstance(geom, (coal.Cylinder, coal.Cone, coal.Capsule)):
        extra = geom.radius if isinstance(geom, coal.Capsule) else 0.0
        return geom.radius, geom.halfLength + extra
    if isinstance(geom, coal.Box):
        return float(np.linalg.norm(geom.halfSide)), float(np.linalg.norm(geom.halfSide))
    try:  # meshes and other shapes: the bounding sphere of their AABB
        geom.computeLocalAABB()
        aabb = geom.aabb_local
        r = 0.5 * float(np.linalg.norm(np.asarray(aabb.max_) - np.asarray(aabb.min_)))
        return r, r
    except Exception:  # noqa: BLE001 - an exotic shape only loses its say in the stack's size
        return 0.0, 0.0


def _check_drawn(sm: SloshModel, name: str, reach: float) -> None:
    if not reach <= MAX_DRAWN_M:  # also NaN: an overflowing <box size>, origin or mesh
        raise SloshModelError(f"{sm.source}: <visual> {name!r} reaches {reach:.3g} m from the CM, beyond "
                              f"the {MAX_DRAWN_M:g} m the viewer draws (a size or origin too large?)")


def _principal(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Principal moments, axes and the index of the axis nearest the root z axis."""
    moments, axes = np.linalg.eigh(inertia)
    k = int(np.argmax(np.abs(axes[2, :])))
    return moments, axes, k


def _align_z(direction: np.ndarray) -> np.ndarray:
    """A rotation taking +z to the unit vector ``direction``."""
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    return pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), d).toRotationMatrix()


def _geometry_object(name, joint, frame, placement, shape, rgba) -> pin.GeometryObject:
    obj = pin.GeometryObject(name, int(joint), int(frame), placement, shape)
    obj.meshColor = np.array(rgba, dtype=float)
    return obj


def _cylinder_between(name, joint, frame, a, b, radius, rgba) -> pin.GeometryObject:
    """A cylinder from point a to point b (joint frame)."""
    import coal  # (Pinocchio's collision library, optional: only the viewer's shapes need it)
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = float(np.linalg.norm(b - a))
    placement = pin.SE3(_align_z(b - a), 0.5 * (a + b))
    return _geometry_object(name, joint, frame, placement, coal.Cylinder(radius, length), rgba)


def _urdf_visuals(sm: SloshModel, mesh_dirs) -> pin.GeometryModel:
    """The URDF's own ``<visual>`` geometry (Pinocchio's loader), meshes checked."""
    try:
        geom = pin.buildGeomFromUrdf(sm.model, str(sm.source), pin.GeometryType.VISUAL,
                                     package_dirs=[str(_parent_dir(sm.source))])
    except (RuntimeError, ValueError) as e:
        raise SloshModelError(f"{sm.source}: cannot load the <visual> geometry ({e})") from None
    check_geometry(geom, sm.source, mesh_dirs)
    return geom


def _default_core(sm: SloshModel, link: str, jid: int, fid: int) -> pin.GeometryObject:
    """The uniform cylinder of the core's mass and principal moments."""
    import coal  # (Pinocchio's collision library, optional: only the viewer's shapes need it)
    body = sm.model.inertias[1]
    m = body.mass
    moments, axes, k = _principal(body.inertia)
    i_ax = moments[k]
    i_tr = float(np.delete(moments, k).mean())
    r = math.sqrt(2.0 * i_ax / m)
    h = math.sqrt(max(12.0 * i_tr / m - 3.0 * r * r, (0.1 * r) ** 2))
    placement = pin.SE3(_align_z(axes[:, k]), body.lever)
    return _geometry_object(f"{link}_default", jid, fid, placement, coal.Cylinder(r, h), CORE_RGBA)


def _default_slosh(sm: SloshModel, link: str, sj, fid: int) -> list[pin.GeometryObject]:
    """A slug as its sphere; a pendulum as a bob at its CM inside a translucent tank on the pivot."""
    import coal  # (Pinocchio's collision library, optional: only the viewer's shapes need it)
    model, jid = sm.model, sj.joint_id
    body = model.inertias[jid]
    if sj.kind == "slug":
        r = math.sqrt(2.5 * float(np.trace(body.inertia)) / 3.0 / body.mass)
        return [_geometry_object(f"{link}_default", jid, fid, pin.SE3.Identity(), coal.Sphere(r), SLOSH_RGBA)]
    arm = float(np.linalg.norm(body.lever))
    r_bob = max(0.25 * arm, 1e-3)
    bob = _geometry_object(f"{link}_default", jid, fid, pin.SE3(np.eye(3), body.lever), coal.Sphere(r_bob),
                           SLOSH_RGBA)
    parent = model.parents[jid]
    tank = _geometry_object(f"{link}_tank_default", parent, _body_frame(sm, parent), model.jointPlacements[jid],
                            coal.Sphere(max(1.3 * arm, 2 * r_bob)), TANK_RGBA)
    return [bob, tank]


def _default_fixed_part(sm: SloshModel, link: str, frame, fid: int) -> list[pin.GeometryObject]:
    """A fixed part merged into its parent body: a sphere of its own inertia, if it has any."""
    import coal  # (Pinocchio's collision library, optional: only the viewer's shapes need it)
    inertia = _link_inertia(sm, link)
    if inertia is None:
        return []
    m, com, i = inertia
    mean = float(np.trace(i)) / 3.0
    r = math.sqrt(2.5 * mean / m) if mean > 0 else 0.05
    return [_geometry_object(f"{link}_default", frame.parentJoint, fid,
                             frame.placement * pin.SE3(np.eye(3), com), coal.Sphere(r), TANK_RGBA)]


def _add_defaults(sm: SloshModel, geom: pin.GeometryModel) -> None:
    """Default visuals for the links the URDF gives none."""
    model = sm.model
    have = {model.frames[o.parentFrame].name for o in geom.geometryObjects}
    slosh_by_joint = {j.joint_id: j for j in sm.slosh}
    for link in sm.link_names:
        if link in have:
            continue
        fid = model.getFrameId(link)
        frame = model.frames[fid]
        jid = frame.parentJoint
        if jid == 1 and frame.placement.isIdentity():  # the core (root link)
            objs = [_default_core(sm, link, jid, fid)]
        elif jid in slosh_by_joint and frame.placement.isIdentity():
            objs = _default_slosh(sm, link, slosh_by_joint[jid], fid)
        else:
            objs = _default_fixed_part(sm, link, frame, fid)
        for obj in objs:
            geom.addGeometryObject(obj)


def _add_arms(sm: SloshModel, geom: pin.GeometryModel) -> None:
    """Pendulum arms: pivot to CM, body-fixed in the pendulum."""
    for sj in sm.slosh:
        lever = sm.model.inertias[sj.joint_id].lever
        if sj.kind == "pendulum" and np.linalg.norm(lever) > 1e-9:
            fid = _body_frame(sm, sj.joint_id)
            geom.addGeometryObject(_cylinder_between(f"{sj.name}_arm", sj.joint_id, fid, np.zeros(3),
                                                     lever, 0.08 * np.linalg.norm(lever), ARM_RGBA))


def _add_spin_marker(sm: SloshModel, geom: pin.GeometryModel) -> None:
    """A body-fixed radial boom on top of the core, so that the spin shows."""
    model = sm.model
    radius, _, top = stack_extent(sm, geom)
    fid = model.getFrameId(sm.link_names[0])
    axes = _root_axes(sm)
    spin, trans = axes[:, 0], axes[:, 1]
    centre = model.inertias[1].lever
    z_top = top * spin + (centre - (centre @ spin) * spin)
    a = z_top + 0.3 * radius * trans
    b = z_top + 1.35 * radius * trans
    geom.addGeometryObject(_cylinder_between("spin_marker", 1, fid, a, b, 0.04 * radius, MARKER_RGBA))


def visual_model(sm: SloshModel, mesh_dirs=()) -> pin.GeometryModel:
    """The URDF's ``<visual>`` geometry (Pinocchio's loader), defaults for links without any, plus
    display aids: each pendulum's arm (pivot to CM) and a body-fixed radial marker on the core (the
    stack is axisymmetric, so without it the spin is invisible).

    Defaults: core (with the fixed parts merged into it) as the uniform cylinder of the same mass and
    principal moments (I_axial = m r^2/2, I_transverse = m (3 r^2 + h^2)/12), a fixed part as the sphere
    of its mass and mean moment (I = 2/5 m r^2), a slug as its sphere, a pendulum as a bob at its CM
    inside a translucent tank centred on the pivot.

    Mesh files and their textures come only from the URDF's folder tree or ``mesh_dirs``
    (:func:`slosh_pin.viz.meshes.check_geometry`).
    """
    import coal  # noqa: F401 - (Pinocchio's collision library, optional: fail before loading anything)
    geom = _urdf_visuals(sm, mesh_dirs)
    _add_defaults(sm, geom)
    _add_arms(sm, geom)
    _add_spin_marker(sm, geom)
    return geom


def _parent_dir(source):
    return Path(str(source)).resolve().parent


def _body_frame(sm: SloshModel, joint_id: int) -> int:
    for fid, f in enumerate(sm.model.frames):
        if f.parentJoint == joint_id and f.type == pin.FrameType.BODY:
            return fid
    return 0


def _link_inertia(sm: SloshModel, link: str):
    """(mass, CM, inertia) of one URDF link from the file (fixed parts are merged in the model)."""
    root = ET.parse(str(sm.source)).getroot()
    for el in root.findall("link"):
        if el.get("name") != link:
            continue
        inertial = el.find("inertial")
        if inertial is None or inertial.find("mass") is None:
            return None
        m = float(inertial.find("mass").get("value"))
        o = inertial.find("origin")
        com = np.array([float(x) for x in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()])
        ie = inertial.find("inertia")
        g = (lambda k: float(ie.get(k, 0.0))) if ie is not None else (lambda k: 0.0)
        i = np.array([[g("ixx"), g("ixy"), g("ixz")], [g("ixy"), g("iyy"), g("iyz")],
                      [g("ixz"), g("iyz"), g("izz")]])
        return m, com, i
    return None


def _root_axes(sm: SloshModel) -> np.ndarray:
    """Columns: the stack's spin axis and two transverse unit vectors (root frame)."""
    ax = stack_axes(sm)
    spin = ax.spin
    t1 = ax.transverse
    t2 = np.cross(spin, t1)
    return np.column_stack([spin, t1, t2])


def stack_extent(sm: SloshModel, geom: pin.GeometryModel) -> tuple[float, float, float]:
    """(radius about the spin axis, lowest and highest axial coordinate) of the visuals at the neutral
    pose, m, measured along the stack's spin axis through the system CM (root frame)."""
    model = sm.model
    data = model.createData()
    gdata = pin.GeometryData(geom)
    q = pin.neutral(model)
    pin.forwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, geom, gdata)
    axes = stack_axes(sm)
    spin, com = axes.spin, axes.com
    radius, lo, hi = 0.0, math.inf, -math.inf
    for k, obj in enumerate(geom.geometryObjects):
        if obj.name == "spin_marker":
            continue
        m = gdata.oMg[k]
        c = m.translation - com
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused just below
            rad, half = _shape_extent(obj.geometry)
            _check_drawn(sm, obj.name, float(np.linalg.norm(c)) + max(rad, half))
        ax = float(c @ spin)
        perp = float(np.linalg.norm(c - ax * spin))
        local_axis = m.rotation.T @ spin  # extent along the spin axis of a shape aligned with local z
        along = half * abs(local_axis[2]) + rad * math.sqrt(max(0.0, 1 - local_axis[2] ** 2))
        radius = max(radius, perp + rad)
        lo, hi = min(lo, ax - along), max(hi, ax + along)
    if lo == math.inf:  # no visuals at all
        r = math.sqrt(axes.i_spin / axes.mass)
        radius, lo, hi = r, -r, r
    return radius, lo + float(com @ spin), hi + float(com @ spin)


@dataclass
class Frame:
    """One displayed instant (world frame, display pose unless ``true``).

    t: simulated time, s; index: History sample (or -1 if interpolated between samples);
    placements: geometry name -> 4x4 world transform as displayed; com: system CM, m;
    momentum: unit angular momentum about the CM; spin_axis: displayed unit spin axis;
    true_spin_axis: the body spin axis without exaggeration; nutation: true angle, rad.
    """
    t: float
    index: int
    placements: dict
    com: np.ndarray
    momentum: np.ndarray
    spin_axis: np.ndarray
    true_spin_axis: np.ndarray
    nutation: float


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    n = np.linalg.norm(axis)
    if n < 1e-15 or angle == 0.0:
        return np.eye(3)
    return pin.exp3(axis / n * angle)


def tilt(h: np.ndarray, s: np.ndarray, factor: float) -> tuple[np.ndarray, float]:
    """The rotation about ``h x s`` that turns unit vector ``s`` to ``factor`` times its angle from unit
    vector ``h`` (same plane), and that true angle (rad)."""
    theta = math.atan2(np.linalg.norm(np.cross(h, s)), float(h @ s))
    return _rotation(np.cross(h, s), (factor - 1.0) * theta), theta


def swing_scaled(rot: np.ndarray, arm: np.ndarray, factor: float) -> np.ndarray:
    """A joint rotation with its swing (of unit ``arm``, joint frame) scaled by ``factor``, twist kept.

    rot = S T, S the shortest rotation taking arm to rot @ arm, T a twist about arm."""
    moved = rot @ arm
    axis = np.cross(arm, moved)
    phi = math.atan2(np.linalg.norm(axis), float(arm @ moved))
    swing = _rotation(axis, phi)
    twist = swing.T @ rot
    return _rotation(axis, factor * phi) @ twist


class Stage:
    """A model with its visuals, able to turn History states into display :class:`Frame` s."""

    def __init__(self, sm: SloshModel, geom: pin.GeometryModel | None = None, exaggerate: float = 1.0,
                 core_opacity: float | None = CORE_OPACITY, mesh_dirs=()):
        if not (isinstance(exaggerate, (int, float)) and math.isfinite(exaggerate) and exaggerate >= 1):
            raise SloshModelError(f"--exaggerate {exaggerate!r}: must be a finite number >= 1")
        self.sm = sm
        self.model = sm.model
        self.data = sm.model.createData()
        self.geom = visual_model(sm, mesh_dirs) if geom is None else geom
        if core_opacity is not None:  # see through the core to the tank, the slosh bodies and the CM
            for obj in self.geom.geometryObjects:
                if obj.parentJoint == 1 and obj.name != "spin_marker":
                    obj.meshColor = np.array([*obj.meshColor[:3], min(float(obj.meshColor[3]), core_opacity)])
        self.gdata = pin.GeometryData(self.geom)
        self.exaggerate = float(exaggerate)
        self.radius, self.bottom, self.top = stack_extent(sm, self.geom)
        self.axes = stack_axes(sm)
        # the overlay length: from the CM to beyond the far end of the stack
        com_ax = float(self.axes.com @ self.axes.spin)
        self.length = 1.6 * max(self.top - com_ax, com_ax - self.bottom, self.radius)
        self.pendulums = []
        for sj in sm.slosh:
            lever = np.asarray(sm.model.inertias[sj.joint_id].lever)
            if sj.kind == "pendulum" and np.linalg.norm(lever) > 1e-12:
                self.pendulums.append((sj, lever / np.linalg.norm(lever)))

    def check_history(self, hist: History) -> None:
        """The history must come from this model's structure (same q layout and slosh joints)."""
        nq = self.model.nq
        if hist.q.ndim != 2 or hist.q.shape[1] != nq:
            raise SloshModelError(
                f"history of {hist.model!r} ({hist.source}): q has {hist.q.shape[-1]} coordinates, model "
                f"{self.sm.name!r} ({self.sm.source}) has {nq}: replay it with the model it was made with")
        names = tuple(j.name for j in self.sm.slosh)
        if tuple(hist.joint_names) != names:
            raise SloshModelError(
                f"history of {hist.model!r} ({hist.source}): slosh joints {list(hist.joint_names)}, model "
                f"{self.sm.name!r} ({self.sm.source}) has {list(names)}: replay it with the model it was "
                "made with")

    def display_q(self, q: np.ndarray) -> np.ndarray:
        """q with each pendulum's swing magnified by the exaggeration factor."""
        if self.exaggerate == 1.0 or not self.pendulums:
            return q
        qd = q.copy()
        for sj, arm in self.pendulums:
            i = sj.idx_q
            rot = pin.Quaternion(q[i:i + 4]).normalized().toRotationMatrix()
            new = swing_scaled(rot, arm, self.exaggerate)
            qd[i:i + 4] = pin.Quaternion(new).coeffs()
        return qd

    def frame(self, t: float, q: np.ndarray, h_world: np.ndarray, index: int = -1) -> Frame:
        """Display frame of state q (momentum ``h_world``, N m s, about the CM)."""
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q)
        com = pin.centerOfMass(model, data, q, False).copy()
        s = data.oMi[1].rotation @ self.axes.spin
        h = np.asarray(h_world, float) / np.linalg.norm(h_world)
        rot, theta = tilt(h, s, self.exaggerate)
        if self.exaggerate != 1.0 and self.exaggerate * math.degrees(theta) > MAX_DISPLAY_NUTATION_DEG:
            raise SloshModelError(
                f"--exaggerate {self.exaggerate:g}: the nutation reaches {math.degrees(theta):.4g} deg at "
                f"t = {t:.6g} s, displayed {self.exaggerate * math.degrees(theta):.4g} deg > "
                f"{MAX_DISPLAY_NUTATION_DEG:g} deg: use a smaller factor")
        qd = self.display_q(q)
        if qd is not q:
            pin.forwardKinematics(model, data, qd)
        pin.updateGeometryPlacements(model, data, self.geom, self.gdata)
        disp = pin.SE3(rot, com - rot @ com)  # turn about the CM
        placements = {}
        for k, obj in enumerate(self.geom.geometryObjects):
            placements[obj.name] = (disp * self.gdata.oMg[k]).homogeneous
        return Frame(float(t), index, placements, com, h, rot @ s, s, theta)

    def frames(self, hist: History, times: np.ndarray) -> list[Frame]:
        """Frames at simulated ``times`` (s): the sample itself where a time is a sample time (to 1e-9
        of the sample spacing), else the configuration interpolated on the Lie group
        (``pin.interpolate``) between the two neighbouring samples."""
        self.check_history(hist)
        t = hist.t
        spacing = float(np.min(np.diff(t))) if len(t) > 1 else 1.0
        out = []
        for tk in times:
            j = int(np.clip(np.searchsorted(t, tk), 0, len(t) - 1))
            if j > 0 and abs(t[j - 1] - tk) < abs(t[j] - tk):
                j -= 1
            if abs(t[j] - tk) <= 1e-9 * spacing:
                out.append(self.frame(t[j], hist.q[j], hist.momentum[j], j))
                continue
            i0 = max(0, int(np.searchsorted(t, tk)) - 1)
            i1 = min(i0 + 1, len(t) - 1)
            a = (tk - t[i0]) / (t[i1] - t[i0]) if i1 > i0 else 0.0
            q = pin.interpolate(self.model, hist.q[i0], hist.q[i1], float(a))
            h = (1 - a) * hist.momentum[i0] + a * hist.momentum[i1]
            out.append(self.frame(tk, q, h, -1))
        return out

    def trace(self, hist: History) -> np.ndarray:
        """(n, 3) displayed spin-axis tip (CM + length * spin axis) at every History sample, m."""
        self.check_history(hist)
        model, data = self.model, self.data
        tips = np.empty((len(hist.t), 3))
        for i, q in enumerate(hist.q):
            pin.forwardKinematics(model, data, q)
            com = pin.centerOfMass(model, data, q, False)
            s = data.oMi[1].rotation @ self.axes.spin
            h = hist.momentum[i] / np.linalg.norm(hist.momentum[i])
            rot, _ = tilt(h, s, self.exaggerate)
            tips[i] = com + self.length * (rot @ s)
        return tips


def strobe_periods(speed: float, period: float, fps: float = 30.0) -> int:
    """Spin periods per strobe frame: 1, or more when ``speed`` would need more than ``fps`` frames
    per second of playback."""
    return max(1, int(math.ceil(speed / (fps * period) - 1e-9)))


def frame_times(hist: History, speed: float, strobe: bool, fps: float = 30.0) -> np.ndarray:
    """Simulated times (s) of the displayed frames.

    Faithful: every k-th sample, k such that frames come at most ``fps`` per second of playback
    (playback time = simulated time / speed). Strobe: multiples of the spin period 2 pi / w (one frame
    per period, or per m periods when the speed would need more than ``fps`` frames per second).
    """
    t = hist.t
    if len(t) < 2:
        raise SloshModelError(f"history of {hist.model!r}: needs at least two samples to animate")
    if strobe:
        period = 2.0 * math.pi / hist.w
        m = strobe_periods(speed, period, fps)
        n = int(math.floor((t[-1] - t[0]) / (m * period) + 1e-9))
        if n < 1:
            raise SloshModelError(
                f"history of {hist.model!r}: {t[-1] - t[0]:.6g} s is shorter than one strobe interval "
                f"({m * period:.6g} s): simulate longer or drop --strobe")
        return t[0] + m * period * np.arange(n + 1)
    spacing = float(np.median(np.diff(t)))
    k = max(1, int(round(speed / fps / spacing)))
    idx = np.arange(0, len(t), k)
    if idx[-1] != len(t) - 1:
        idx = np.append(idx, len(t) - 1)
    return t[idx]
