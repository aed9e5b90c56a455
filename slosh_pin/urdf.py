"""Load a spacecraft with slosh bodies from URDF into a Pinocchio model.

The convention (docs/urdf.md):

* the root link is the core body and gets a Pinocchio free-flyer joint (6 DOF);
* ``fixed`` joints merge their child rigidly into the parent (e.g. non-sloshing propellant m3);
* a ``floating`` joint marks a slosh body; a top-level ``<slosh joint=... model="pendulum|slug"
  stiffness=... damping=.../>`` element names it, and the loader turns it into a
  ``JointModelSpherical`` at the joint origin (the pivot), quaternion state;
* stiffness in N m/rad and damping in N m s/rad, one value or three (x y z of the joint frame).

Everything is checked here so that a bad file fails with a :class:`SloshModelError` naming the file,
the element and the value, never with a traceback from inside Pinocchio. The mass-property rules
(docs/hardening.md, "Bad input"):

* every ``<inertial>``: mass finite and > 0 kg; an ``<inertia>`` with ixx, iyy, izz (products default
  to 0), all finite, symmetric positive semi-definite (a point mass, inertia 0, is allowed);
* the triangle inequality on the principal moments (I1 <= I2 + I3, what any real mass distribution
  obeys) for every link EXCEPT the links of a ``model="pendulum"`` slosh body: a pendulum's inertia is a
  lumped-fluid parameter of an equivalent mechanical model, not a rigid body's (the paper's Triana
  pendulum has transverse moments 0 and a moment Io m2/145 about its axis, which no rigid body has);
* every moving body must have inertia in every direction it can turn, else the mass matrix is singular:
  the core body (root link plus everything fixed to it) about its CM, each slosh body (its link plus
  everything fixed to it) about its pivot. A point-mass pendulum therefore needs a moment about its arm.
"""
from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .budget import check_model
from .errors import SloshModelError, finite_numbers
from .params import PARAMS, joint_updates
from .springs import DEFAULT_LAW, SPRING_LAWS

SLOSH_KINDS = ("pendulum", "slug")
SUPPORTED_JOINTS = ("fixed", "floating")
SLOSH_ATTRIBUTES = ("joint", "model", "stiffness", "damping", "spring")

#: Relative tolerance of the inertia checks: the builder writes 12 significant digits, so a tensor
#: that is exactly on the boundary (a point mass, a thin rod, a flat plate) may miss it by ~1e-12.
INERTIA_RTOL = 1e-9
#: A moving body whose smallest moment about its joint is below this fraction of its largest has, in
#: double precision, no inertia in that direction: the mass matrix would be numerically singular.
SINGULAR_RTOL = 1e-12
#: Largest URDF file read (bytes): the bundled ones are 1-4 kB, a stack of 1000 slosh bodies ~0.5 MB.
MAX_URDF_BYTES = 8 * 2 ** 20
#: Longest attribute value (characters): names, numbers and mesh paths are far shorter.
MAX_ATTRIBUTE_CHARS = 4096


#: Named views of the state (Pinocchio's layout), instead of raw offsets: the core body's free-flyer
#: joint ROOT holds q[ROOT_Q] = position (m, ROOT_POSITION) and attitude quaternion (x, y, z, w,
#: ROOT_QUATERNION); v[ROOT_V] = linear (m/s, ROOT_LINEAR) and angular velocity (rad/s, ROOT_ANGULAR),
#: both in the root frame. A slosh joint's views are :attr:`SloshJoint.q_slice` / ``v_slice``, and
#: :meth:`SloshModel.q_slice` / ``v_slice`` take any joint's name.
ROOT = "root"
ROOT_Q, ROOT_POSITION, ROOT_QUATERNION = slice(0, 7), slice(0, 3), slice(3, 7)
ROOT_V, ROOT_LINEAR, ROOT_ANGULAR = slice(0, 6), slice(0, 3), slice(3, 6)


@dataclass(frozen=True)
class SloshJoint:
    """One slosh body's pivot: a spherical joint with a diagonal spring and damper (joint frame).

    kind: "pendulum" or "slug" (the URDF's ``<slosh model=...>``); stiffness: N m/rad about x, y, z;
    damping: N m s/rad about x, y, z; spring: its law's name in :data:`slosh_pin.springs.SPRING_LAWS`.
    idx_q / idx_v: where the joint's quaternion (x, y, z, w) and angular rate live in q and v.
    """

    name: str
    kind: str
    joint_id: int
    idx_q: int
    idx_v: int
    stiffness: tuple[float, float, float]
    damping: tuple[float, float, float]
    spring: str = DEFAULT_LAW

    @property
    def q_slice(self) -> slice:
        """The joint's quaternion (x, y, z, w) in q."""
        return slice(self.idx_q, self.idx_q + 4)

    @property
    def v_slice(self) -> slice:
        """The joint's relative angular rate (rad/s, child frame) in v."""
        return slice(self.idx_v, self.idx_v + 3)


@dataclass(frozen=True)
class SloshModel:
    """A loaded stack: the Pinocchio model plus the slosh joints' spring/damper parameters.

    ``source`` is the file it came from (for error messages). ``model.gravity`` is zero: the paper's
    stack is in free space.
    """

    name: str
    source: str
    model: pin.Model
    slosh: tuple[SloshJoint, ...]
    link_names: tuple[str, ...] = field(default=())

    def joint(self, name: str) -> SloshJoint:
        for j in self.slosh:
            if j.name == name:
                return j
        raise SloshModelError(
            f"{self.source}: no slosh joint named {name!r} (slosh joints: "
            f"{', '.join(j.name for j in self.slosh) or 'none'})")

    def q_slice(self, joint: str) -> slice:
        """Where joint ``joint`` (a slosh joint's name, or :data:`ROOT`) lives in q."""
        return ROOT_Q if joint == ROOT else self.joint(joint).q_slice

    def v_slice(self, joint: str) -> slice:
        """Where joint ``joint`` (a slosh joint's name, or :data:`ROOT`) lives in v."""
        return ROOT_V if joint == ROOT else self.joint(joint).v_slice

    @property
    def quaternions(self) -> tuple[tuple[str, slice], ...]:
        """(what, q slice) of every quaternion in q: the core's attitude, then each slosh joint's."""
        return (("core body (free-flyer)", ROOT_QUATERNION),) + tuple(
            (f"slosh joint {j.name!r}", j.q_slice) for j in self.slosh)

    def set(self, settings, value=None) -> "SloshModel":
        """Copy with pivot parameters set in the parameter language (:mod:`slosh_pin.params`):
        ``sm.set("tank_*.damping", 10.0)`` or ``sm.set({"tank_pivot.stiffness.xy": 30.0, ...})``.
        A glob ties every matching slosh joint to the value; SI units (N m/rad, N m s/rad)."""
        settings = {settings: value} if isinstance(settings, str) else dict(settings)
        return self.with_joint_params(joint_updates(self.slosh, settings, self.source))

    def with_params(self, **overrides) -> "SloshModel":
        """Copy with pivot parameters replaced, e.g. ``with_params(tank_pivot_damping=10.0)``: the
        keyword spelling of :meth:`set` (``JOINT_stiffness`` / ``JOINT_damping``, all three axes)."""
        settings = {}
        for key, value in overrides.items():
            joint, _, param = key.rpartition("_")
            if param not in PARAMS or not joint:
                raise SloshModelError(
                    f"{self.source}: unknown parameter {key!r}: use JOINT_stiffness or JOINT_damping")
            self.joint(joint)  # an exact name (no glob in a keyword): raises listing the joints
            settings[f"{joint}.{param}"] = value
        return self.set(settings)

    def with_joint_params(self, params: dict[str, dict]) -> "SloshModel":
        """Copy with ``{joint: {"stiffness": k, "damping": c}}`` replaced (N m/rad, N m s/rad)."""
        names = {j.name for j in self.slosh}
        for jn, p in params.items():
            if jn not in names:
                self.joint(jn)  # raises with the list of valid names
            for param in p:
                if param not in ("stiffness", "damping"):
                    raise SloshModelError(
                        f"{self.source}: joint {jn!r}: unknown parameter {param!r} "
                        "(use stiffness or damping)")
        new = []
        for j in self.slosh:
            p = params.get(j.name, {})
            k = _triple(p["stiffness"], self.source, f"{j.name}.stiffness") if "stiffness" in p else j.stiffness
            c = _triple(p["damping"], self.source, f"{j.name}.damping") if "damping" in p else j.damping
            sj = SloshJoint(j.name, j.kind, j.joint_id, j.idx_q, j.idx_v, k, c, j.spring)
            if p:
                _check_free_damping(self, sj, f"joint {j.name!r}: damping")
            new.append(sj)
        return SloshModel(self.name, self.source, self.model, tuple(new), self.link_names)


def _triple(value, source: str, where: str) -> tuple[float, float, float]:
    """One number or three -> three finite non-negative floats, else a SloshModelError."""
    if isinstance(value, str):
        parts = value.replace(",", " ").split(" ")
        parts = [w for w in parts if w]
        finite_numbers(parts, len(parts), f"{source}: {where}={value!r}")
    elif np.ndim(value) == 0:
        parts = [value]
    else:
        parts = list(np.ravel(value))
    if len(parts) not in (1, 3):
        raise SloshModelError(
            f"{source}: {where}={value!r}: give one value or three (x y z), got {len(parts)}")
    try:
        vals = [float(p) for p in parts]
    except (TypeError, ValueError, OverflowError):
        raise SloshModelError(f"{source}: {where}={value!r}: not a number") from None
    for v in vals:
        if not math.isfinite(v) or v < 0:
            raise SloshModelError(f"{source}: {where}={value!r}: must be finite and >= 0")
    if len(vals) == 1:
        vals = vals * 3
    return (vals[0], vals[1], vals[2])


def _floats(text, n: int, source: str, where: str, default=None) -> np.ndarray:
    if text is None:
        if default is None:
            raise SloshModelError(f"{source}: {where}: missing")
        return np.array(default, dtype=float)
    return finite_numbers(text, n, f"{source}: {where}={text!r}")


def _origin(elem, source: str, where: str) -> pin.SE3:
    o = elem.find("origin")
    if o is None:
        return pin.SE3.Identity()
    xyz = _floats(o.get("xyz"), 3, source, f"{where}/origin xyz", default=[0, 0, 0])
    rpy = _floats(o.get("rpy"), 3, source, f"{where}/origin rpy", default=[0, 0, 0])
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)


def _moments(values) -> str:
    return ", ".join(f"{e:.6g}" for e in values)


def _inertia(link, source: str, lumped: bool) -> pin.Inertia | None:
    """The link's spatial inertia in the link frame, validated; None when it has no <inertial>.

    lumped: the link belongs to a pendulum slosh body, whose inertia is a lumped-fluid parameter: the
    triangle inequality is not required (see the module doc).
    """
    name = link.get("name")
    inertial = link.find("inertial")
    if inertial is None:
        return None
    where = f"link {name!r} <inertial>"
    m_el = inertial.find("mass")
    if m_el is None or m_el.get("value") is None:
        raise SloshModelError(f"{source}: {where}: no <mass value=...>")
    mass = _floats(m_el.get("value"), 1, source, f"{where} mass")[0]
    if not mass > 0:
        raise SloshModelError(f"{source}: {where}: mass={m_el.get('value')!r} must be > 0 kg")
    i_el = inertial.find("inertia")
    if i_el is None:
        raise SloshModelError(f"{source}: {where}: no <inertia ixx=.. iyy=.. izz=../> (kg m^2; write "
                              'ixx="0" iyy="0" izz="0" for a point mass)')
    comps = {}
    for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
        raw = i_el.get(key)
        if raw is None and key in ("ixx", "iyy", "izz"):
            raise SloshModelError(f"{source}: {where} <inertia>: {key} missing (kg m^2)")
        comps[key] = 0.0 if raw is None else _floats(raw, 1, source, f"{where} inertia {key}")[0]
    inertia = np.array([[comps["ixx"], comps["ixy"], comps["ixz"]],
                        [comps["ixy"], comps["iyy"], comps["iyz"]],
                        [comps["ixz"], comps["iyz"], comps["izz"]]])
    with np.errstate(all="ignore"):
        eig = np.linalg.eigvalsh(inertia) if np.all(np.isfinite(inertia * inertia)) else None
    if eig is None or not np.all(np.isfinite(eig)):
        raise SloshModelError(f"{source}: {where}: inertia components too large (overflow)")
    scale = float(np.abs(eig).max())
    if eig[0] < -INERTIA_RTOL * scale:
        raise SloshModelError(
            f"{source}: {where}: inertia is not positive semi-definite (principal moments "
            f"{_moments(eig)} kg m^2)")
    if not lumped and eig[2] > (eig[0] + eig[1]) + INERTIA_RTOL * scale:
        raise SloshModelError(
            f"{source}: {where}: principal moments {_moments(eig)} kg m^2 violate the triangle "
            f"inequality ({eig[2]:.6g} > {eig[0]:.6g} + {eig[1]:.6g}): no mass distribution has this "
            "inertia (only a pendulum slosh body, a lumped fluid, is exempt)")
    placement = _origin(inertial, source, where)
    rot = placement.rotation
    return pin.Inertia(mass, placement.translation, rot @ inertia @ rot.T)


def _read_bytes(p: Path, source: str) -> bytes:
    """The file's bytes, refused above MAX_URDF_BYTES before reading (never more is read)."""
    try:
        with open(p, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            if size > MAX_URDF_BYTES:
                raise SloshModelError(f"{source}: {size} bytes, larger than the {MAX_URDF_BYTES} a "
                                      "URDF may have (slosh_pin.urdf.MAX_URDF_BYTES)")
            data = f.read(MAX_URDF_BYTES + 1)
    except OSError as e:
        raise SloshModelError(f"{source}: cannot read ({e.strerror or e})") from None
    if len(data) > MAX_URDF_BYTES:
        raise SloshModelError(f"{source}: larger than the {MAX_URDF_BYTES} bytes a URDF may have")
    return data


def _check_lengths(root: ET.Element, source: str) -> None:
    """Every attribute value at most MAX_ATTRIBUTE_CHARS long (names, numbers, paths are short)."""
    for el in root.iter():
        for key, value in el.attrib.items():
            if len(value) > MAX_ATTRIBUTE_CHARS:
                raise SloshModelError(f"{source}: <{el.tag} {key}=...>: value of {len(value)} characters, "
                                      f"longer than the {MAX_ATTRIBUTE_CHARS} allowed")


def _read_root(path: str | Path) -> tuple[ET.Element, str]:
    """The parsed <robot> element. The file is read whole and parsed in one call: expat, fed in
    pieces as ``ET.parse`` does, rescans a long token at every piece (quadratic: a 16 MB attribute took
    2.6 s, 200 MB ran past 120 s); in one call it is linear (16 MB: 0.12 s)."""
    source = str(path)
    p = Path(path)
    try:
        is_file = p.is_file()
    except (OSError, ValueError):  # e.g. an embedded NUL, a name too long for the OS
        is_file = False
    if not is_file:
        raise SloshModelError(f"{source}: no such file")
    data = _read_bytes(p, source)
    try:
        root = ET.fromstring(data)
    except ET.ParseError as e:
        raise SloshModelError(f"{source}: not valid XML ({e})") from None
    except (ValueError, LookupError, UnicodeError, RecursionError) as e:  # bad encoding declarations
        raise SloshModelError(f"{source}: not valid XML ({type(e).__name__}: {e})") from None
    if root.tag != "robot":
        raise SloshModelError(f"{source}: not URDF: root element is <{root.tag}>, expected <robot>")
    _check_lengths(root, source)
    _check_slosh_placement(root, source)
    return root, source


def _check_slosh_placement(root: ET.Element, source: str) -> None:
    """A ``<slosh>`` anywhere but directly under ``<robot>`` (e.g. inside its ``<joint>``) would be
    ignored: name it and where it belongs."""
    for parent in root.iter():
        for child in parent:
            if child.tag == "slosh" and parent is not root:
                what = f"<slosh joint={child.get('joint')!r}>" if child.get("joint") else "<slosh>"
                where = f"<{parent.tag} name={parent.get('name')!r}>" if parent.get("name") else f"<{parent.tag}>"
                raise SloshModelError(
                    f"{source}: {what} is inside {where}: a <slosh> element belongs at the top level, "
                    "directly under <robot> (beside the <link> and <joint> elements)")


def _parse_slosh(s, joints: dict, source: str):
    jn = s.get("joint")
    if jn is None:
        raise SloshModelError(f"{source}: <slosh>: no joint=\"...\" attribute naming its floating joint")
    if jn not in joints:
        raise SloshModelError(f"{source}: <slosh joint={jn!r}>: no such joint")
    for attr in s.attrib:
        if attr not in SLOSH_ATTRIBUTES:
            raise SloshModelError(
                f"{source}: <slosh joint={jn!r}>: unknown attribute {attr!r} (allowed: "
                f"{', '.join(SLOSH_ATTRIBUTES)})")
    if joints[jn].get("type") != "floating":
        raise SloshModelError(
            f"{source}: <slosh joint={jn!r}>: joint type is {joints[jn].get('type')!r}, "
            "a slosh joint must be 'floating'")
    kind = s.get("model")
    if kind not in SLOSH_KINDS:
        raise SloshModelError(
            f"{source}: <slosh joint={jn!r}> model={kind!r}: must be one of {SLOSH_KINDS}")
    k = _triple(s.get("stiffness", "0"), source, f"<slosh joint={jn!r}> stiffness")
    if s.get("damping") is None:
        raise SloshModelError(f"{source}: <slosh joint={jn!r}>: damping is required (N m s/rad)")
    c = _triple(s.get("damping"), source, f"<slosh joint={jn!r}> damping")
    spring = s.get("spring", DEFAULT_LAW)
    if spring not in SPRING_LAWS:  # pivot spring laws (docs/urdf.md): slosh_pin.springs
        raise SloshModelError(
            f"{source}: <slosh joint={jn!r}> spring={spring!r}: must be one of {tuple(SPRING_LAWS)}")
    return jn, (kind, k, c, spring)


def load_urdf(path: str | Path, name: str | None = None) -> SloshModel:
    """Parse a URDF file in the slosh_pin convention and build the Pinocchio model (gravity zero)."""
    root, source = _read_root(path)
    links = _read_links(root, source)
    joints, children, parent_of = _read_joints(root, links, source)
    roots = [ln for ln in links if ln not in parent_of]
    if len(roots) != 1:
        raise SloshModelError(
            f"{source}: expected one root link (the core body), found {len(roots)}: {roots}")
    root_link = roots[0]
    slosh_specs = _read_slosh(root, joints, source)

    model = pin.Model()
    model.name = name or root.get("name") or Path(source).stem
    model.gravity = pin.Motion.Zero()
    link_order, slosh_joints, body_of_joint = _build(model, links, children, slosh_specs, root_link, source)
    unreached = [ln for ln in links if ln not in set(link_order)]
    if unreached:
        raise SloshModelError(
            f"{source}: link(s) {', '.join(map(repr, unreached))} not connected to the root link "
            f"{root_link!r} (a cycle of joints?)")

    sm = SloshModel(model.name, source, model, tuple(slosh_joints), tuple(link_order))
    _check_moving_bodies(sm, body_of_joint)
    for sj in sm.slosh:
        if sj.kind == "slug":
            _check_slug(sm, sj)
        _check_free_damping(sm, sj, f"<slosh joint={sj.name!r} model={sj.kind!r}> damping")
    return sm


def _read_links(root: ET.Element, source: str) -> dict[str, ET.Element]:
    links = {}
    for link in root.findall("link"):
        ln = link.get("name")
        if not ln:
            raise SloshModelError(f"{source}: <link> without a name")
        if ln in links:
            raise SloshModelError(f"{source}: link {ln!r} defined twice")
        links[ln] = link
    if not links:
        raise SloshModelError(f"{source}: URDF has no <link>")
    return links


def _read_joints(root: ET.Element, links: dict, source: str) -> tuple[dict, dict[str, list], dict[str, str]]:
    """(joints by name, each link's child joints in document order, each child link's parent link)."""
    joints = {}
    children: dict[str, list] = {}
    parent_of: dict[str, str] = {}
    for j in root.findall("joint"):
        jn = j.get("name")
        jt = j.get("type")
        if not jn:
            raise SloshModelError(f"{source}: <joint> without a name")
        if jn in joints:
            raise SloshModelError(f"{source}: joint {jn!r} defined twice")
        if jn == "root":
            raise SloshModelError(f"{source}: joint 'root': the name is reserved for the core body's "
                                  "free-flyer joint")
        if jt not in SUPPORTED_JOINTS:
            raise SloshModelError(
                f"{source}: joint {jn!r} type={jt!r}: slosh_pin supports only 'fixed' (rigid merge) "
                "and 'floating' (slosh body on a spherical pivot)")
        pe, ce = j.find("parent"), j.find("child")
        pl = None if pe is None else pe.get("link")
        cl = None if ce is None else ce.get("link")
        for role, ln in (("parent", pl), ("child", cl)):
            if ln not in links:
                raise SloshModelError(f"{source}: joint {jn!r} <{role} link={ln!r}>: no such link")
        if pl == cl:
            raise SloshModelError(f"{source}: joint {jn!r}: link {pl!r} is its own parent")
        if cl in parent_of:
            raise SloshModelError(f"{source}: link {cl!r} is the child of two joints")
        parent_of[cl] = pl
        joints[jn] = j
        children.setdefault(pl, []).append(j)
    return joints, children, parent_of


def _read_slosh(root: ET.Element, joints: dict, source: str) -> dict:
    """Each floating joint's (kind, stiffness, damping, spring law) from its ``<slosh>`` element."""
    slosh_specs = {}
    for s in root.findall("slosh"):
        jn, spec = _parse_slosh(s, joints, source)
        if jn in slosh_specs:
            raise SloshModelError(f"{source}: <slosh joint={jn!r}> given twice")
        slosh_specs[jn] = spec
    check_model(len(slosh_specs), source)  # before Pinocchio allocates anything
    for jn, j in joints.items():
        if j.get("type") == "floating" and jn not in slosh_specs:
            raise SloshModelError(
                f"{source}: floating joint {jn!r} has no <slosh joint={jn!r} .../> element: "
                "slosh_pin cannot tell what kind of slosh body it is")
    return slosh_specs


def _build(model: pin.Model, links: dict, children: dict, slosh_specs: dict, root_link: str,
           source: str) -> tuple[list[str], list[SloshJoint], dict[int, str]]:
    """Add the free-flyer core, the slosh joints, every link's inertia and frame to ``model``; returns
    (links in the order reached, the slosh joints, joint id -> the link that starts its body).

    Depth-first, children in document order (an explicit stack: a long chain of fixed joints must not
    hit Python's recursion limit). Task: (link, joint id, placement in the joint frame, kind of the body
    it belongs to ("core", "pendulum", "slug"), whether it starts that body, parent frame)."""
    link_order: list[str] = []
    slosh_joints: list[SloshJoint] = []
    root_id = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    body_of_joint = {root_id: root_link}
    stack = [(root_link, root_id, pin.SE3.Identity(), "core", True, 0)]
    while stack:
        link_name, joint_id, placement, kind, starts_body, parent_frame = stack.pop()
        inertia = _inertia(links[link_name], source, lumped=(kind == "pendulum"))
        if inertia is None and starts_body:
            raise SloshModelError(
                f"{source}: link {link_name!r} has no <inertial>: a core or slosh body needs mass")
        if inertia is not None:
            model.appendBodyToJoint(joint_id, inertia, placement)
        frame = model.addFrame(pin.Frame(link_name, joint_id, parent_frame, placement, pin.FrameType.BODY))
        link_order.append(link_name)
        tasks = []
        for j in children.get(link_name, []):
            jn = j.get("name")
            origin = _origin(j, source, f"joint {jn!r}")
            child = j.find("child").get("link")
            if j.get("type") == "fixed":
                tasks.append((child, joint_id, placement * origin, kind, False, frame))
                continue
            skind, k, c, spring = slosh_specs[jn]
            jid = model.addJoint(joint_id, pin.JointModelSpherical(), placement * origin, jn)
            slosh_joints.append(SloshJoint(jn, skind, jid, model.idx_qs[jid], model.idx_vs[jid], k, c, spring))
            body_of_joint[jid] = child
            tasks.append((child, jid, pin.SE3.Identity(), skind, True, frame))
        stack.extend(reversed(tasks))
    return link_order, slosh_joints, body_of_joint


def _check_moving_bodies(sm: SloshModel, body_of_joint: dict[int, str]) -> None:
    """Each moving body must have inertia about every axis it can turn about (mass matrix regular):
    the core about its CM, a slosh body about its pivot; and the stack's totals must be finite."""
    model = sm.model
    names = {j.joint_id: j.name for j in sm.slosh}
    for jid in range(1, model.njoints):
        inertia = model.inertias[jid]
        with np.errstate(all="ignore"):
            if jid == 1:
                rot = inertia.inertia
                what = f"core body (link {body_of_joint[jid]!r} and the links fixed to it) about its CM"
            else:
                c = inertia.lever
                rot = inertia.inertia + inertia.mass * (c @ c * np.eye(3) - np.outer(c, c))
                what = (f"slosh body of joint {names[jid]!r} (link {body_of_joint[jid]!r} and the links "
                        "fixed to it) about its pivot")
            finite = np.all(np.isfinite(rot)) and np.isfinite(inertia.mass)
            eig = np.linalg.eigvalsh(rot) if finite else None
        if eig is None or not np.all(np.isfinite(eig)):
            raise SloshModelError(f"{sm.source}: {what}: mass properties overflow (values too large)")
        if not eig[2] > 0 or eig[0] <= SINGULAR_RTOL * eig[2]:
            hint = "" if jid == 1 else " (a point-mass pendulum needs a moment of inertia about its arm)"
            raise SloshModelError(
                f"{sm.source}: {what}: rotational inertia is singular (principal moments "
                f"{_moments(eig)} kg m^2): a body free to turn needs inertia about every axis{hint}")


#: Damping values and principal moments closer than this (relative), and a CM closer than this (m)
#: to its pivot, count as equal (:func:`_check_free_damping`, :func:`_sphere_at_pivot`).
SAME_RTOL = 1e-9


def _sphere_shape(sm: SloshModel, sj: SloshJoint) -> tuple[bool, float, np.ndarray]:
    """(whether the joint carries other slosh bodies, its body's CM distance from the pivot in m, its
    principal moments in kg m^2): what makes a sphere turning about its centre (:func:`_check_slug`,
    :func:`_sphere_at_pivot`)."""
    carries = [i for i in range(1, sm.model.njoints) if sj.joint_id in sm.model.supports[i]] != [sj.joint_id]
    inertia = sm.model.inertias[sj.joint_id]
    return carries, float(np.linalg.norm(inertia.lever)), np.linalg.eigvalsh(inertia.inertia)


def _isotropic(moments: np.ndarray) -> bool:
    return bool(moments.max() - moments.min() <= SAME_RTOL * max(1.0, moments.max()))


def _sphere_at_pivot(sm: SloshModel, sj: SloshJoint) -> bool:
    """True when the joint's body is a sphere turning about its own centre: no slosh body below it, CM
    at the pivot, isotropic inertia (a slug, whatever its ``model`` label says)."""
    carries, lever, moments = _sphere_shape(sm, sj)
    return not carries and lever <= SAME_RTOL and _isotropic(moments)


def _damping_problem(c: tuple, free: list[int]) -> tuple | None:
    """None when turns about the ``free`` axes leave the per-axis damping ``c`` as it is (no free axis;
    one free axis and equal values on the other two; two or more free axes and one value); else the
    axes whose damping such a turn mixes."""
    def same(x: float, y: float) -> bool:
        return abs(x - y) <= SAME_RTOL * max(abs(x), abs(y))
    if len(free) == 1:
        a, b = (i for i in range(3) if i != free[0])
        return None if same(c[a], c[b]) else (a, b)
    return None if not free or (same(c[0], c[1]) and same(c[1], c[2])) else (0, 1, 2)


def _check_free_damping(sm: SloshModel, sj: SloshJoint, where: str) -> None:
    """Refuse per-axis damping that a sphere turning about its centre (:func:`_sphere_at_pivot`) would
    carry round with it. The damper acts on the joint's rate in the body's own frame, which turns with
    the sphere about any axis its spring leaves free (stiffness 0): it has no preferred orientation
    there, so damping that a turn about a free axis changes would make its time constant depend on
    whichever frame it happened to start in (Triana's slug with damping (5, 14.38, 30): 121.9, 104.4
    and 106.0 s at three orientations of the slug's joint frame, where one value gives 116.368 s at all
    three: tests/test_urdf_convention.py). Allowed: one value (London's slug damper is one
    coefficient), springs on all three axes, or with one free axis equal values on the other two. Not
    checked (docs/urdf.md): an axisymmetric pendulum unsprung about its axis, as free to twist there,
    and a sphere's springs on some axes only, whose remaining springs point differently in the tank at
    each pose along the free axes."""
    c, k = sj.damping, sj.stiffness
    free = [i for i in range(3) if k[i] <= 0.0]
    mixed = _damping_problem(c, free)
    if mixed is None or not _sphere_at_pivot(sm, sj):  # (the cheap test first: set() runs it per study point)
        return
    names, stiff = "xyz", ", ".join(f"{x:g}" for x in k)
    if len(free) == 1:
        turn = (f"free to turn about {names[free[0]]} (stiffness {stiff} N m/rad), which mixes its "
                f"{names[mixed[0]]} and {names[mixed[1]]} damping")
        fix = (f"equal {names[mixed[0]]} and {names[mixed[1]]} values, one value, or springs on all three "
               "axes")
    else:
        turn = f"free to turn about {' and '.join(names[i] for i in free)} (stiffness {stiff} N m/rad)"
        fix = "one damping value, or springs on at least two axes"
    raise SloshModelError(
        f"{sm.source}: {where}=({', '.join(f'{x:g}' for x in c)}) N m s/rad differs by axis, but the body "
        f"(a sphere about its pivot) is {turn}: the damper acts in the body's own frame, which turns with "
        f"it, so the time constant would depend on that arbitrary frame; give {fix}")


def _check_slug(sm: SloshModel, sj: SloshJoint) -> None:
    """A slug is a sphere spinning about its centre: CM at the pivot, isotropic inertia."""
    carries, lever, moments = _sphere_shape(sm, sj)
    if carries:
        raise SloshModelError(f"{sm.source}: <slosh joint={sj.name!r} model='slug'>: a slug cannot carry "
                              "other slosh bodies")
    if lever > SAME_RTOL:
        raise SloshModelError(
            f"{sm.source}: <slosh joint={sj.name!r} model='slug'>: the slug's CM is "
            f"{lever:.6g} m from its pivot (must be at the pivot)")
    if not _isotropic(moments):
        raise SloshModelError(
            f"{sm.source}: <slosh joint={sj.name!r} model='slug'>: slug inertia is not isotropic "
            f"(principal moments {', '.join(f'{m:.6g}' for m in moments)} kg m^2)")
