"""The parameter language: one way to name what a study, ``--set`` or the API changes.

A name is ``rpm`` or ``JOINT.PARAM[.AXES]``:

* PARAM is ``stiffness`` (N m/rad) or ``damping`` (N m s/rad) of a slosh joint's pivot;
* AXES is a subset of ``xyz`` (the pivot frame's axes; default all three), e.g.
  ``tank_pivot.stiffness.xy`` leaves the swirl-axis stiffness as it is;
* JOINT may be an :mod:`fnmatch` glob: ``tank_*.damping`` ties every matching slosh joint to one value.
  A glob that matches no slosh joint is an error that lists the joints.

A value is one number (every named axis gets it) or one number per named axis (``J.stiffness`` =
``(kx, ky, kz)``, ``J.damping.xy`` = ``(cx, cy)``); a string may separate them by commas or spaces.

This module acts on the joints of a :class:`slosh_pin.urdf.SloshModel` (anything with ``name``,
``stiffness`` and ``damping``) and imports nothing above :mod:`slosh_pin.errors`;
:meth:`SloshModel.set` is its entry point on a model.
"""
from __future__ import annotations

import fnmatch
import math
from dataclasses import dataclass

from .errors import NUMBER, SloshModelError

RPM = "rpm"
PARAMS = ("stiffness", "damping")
AXES = "xyz"
UNITS = {"stiffness": "N m/rad", "damping": "N m s/rad", RPM: "rpm"}
SYNTAX = "rpm or JOINT.PARAM[.AXES] (PARAM stiffness or damping, AXES from xyz, JOINT may be a glob)"


@dataclass(frozen=True)
class Name:
    """A parsed name: ``rpm``, or ``param`` on ``axes`` of the slosh joints ``joints`` (in model order)."""
    text: str
    joints: tuple[str, ...] = ()
    param: str = ""
    axes: str = AXES

    @property
    def is_rpm(self) -> bool:
        return self.text == RPM

    @property
    def unit(self) -> str:
        return UNITS[RPM if self.is_rpm else self.param]

    @property
    def slots(self) -> set[tuple[str, str, str]]:
        """Every (joint, param, axis) the name sets; {("rpm", "", "")} for rpm."""
        if self.is_rpm:
            return {(RPM, "", "")}
        return {(j, self.param, a) for j in self.joints for a in self.axes}


def joint_names(joints) -> list[str]:
    return [j.name for j in joints]


def parse_name(text: str, joints, source: str = "") -> Name:
    """Validate ``text`` against the model's slosh ``joints`` (SloshModelError naming what is wrong)."""
    where = f"{source}: " if source else ""
    text = str(text).strip()
    if text == RPM:
        return Name(RPM)
    parts = text.split(".")
    if len(parts) not in (2, 3) or not parts[0]:
        raise SloshModelError(f"{where}{text!r}: expected {SYNTAX}")
    if parts[1] not in PARAMS:
        raise SloshModelError(f"{where}{text!r}: unknown parameter {parts[1]!r}; expected {SYNTAX}")
    axes = parts[2] if len(parts) == 3 else AXES
    if not axes or any(a not in AXES for a in axes) or len(set(axes)) != len(axes):
        raise SloshModelError(f"{where}{text!r}: axes {axes!r} must be distinct letters from xyz")
    names = joint_names(joints)
    matched = tuple(n for n in names if fnmatch.fnmatchcase(n, parts[0]))
    if not matched:
        raise SloshModelError(f"{where}{text!r}: no slosh joint matches {parts[0]!r} (slosh joints: "
                              f"{', '.join(names) or 'none'})")
    return Name(text, matched, parts[1], "".join(sorted(axes, key=AXES.index)))


def parse_names(texts, joints, source: str = "") -> list[Name]:
    """Parse several names that must not overlap (no joint axis, nor rpm, set by two of them)."""
    out: list[Name] = []
    for text in texts:
        name = parse_name(text, joints, source)
        for other in out:
            common = name.slots & other.slots
            if common:
                j, p, a = sorted(common)[0]
                what = "rpm" if j == RPM else f"{j}.{p}.{a}"
                raise SloshModelError(f"{source + ': ' if source else ''}{other.text!r} and {name.text!r} "
                                      f"both set {what}: name each parameter once")
        out.append(name)
    return out


def axis_values(value, name: Name, source: str = "") -> tuple[float, ...]:
    """One number, or one per axis of ``name`` -> a finite, non-negative float per axis."""
    where = f"{source + ': ' if source else ''}{name.text}={value!r}"
    if isinstance(value, str):
        parts = value.replace(",", " ").split()
    else:
        try:
            parts = [value] if not hasattr(value, "__len__") else list(value)
        except TypeError:
            parts = [value]
    if len(parts) not in (1, len(name.axes)):
        count = ("one", "two", "three")[len(name.axes) - 1]
        raise SloshModelError(f"{where}: give one value or {count} ({', '.join(name.axes)})")
    vals = [number(p, where) for p in parts]
    if not all(math.isfinite(v) and v >= 0 for v in vals):
        raise SloshModelError(f"{where}: must be finite and >= 0 ({name.unit})")
    return tuple(vals * len(name.axes)) if len(vals) == 1 else tuple(vals)


def number(value, where: str) -> float:
    """A float from a number, or from text in the one number syntax both URDF parsers read
    (:data:`slosh_pin.errors.NUMBER`: no ``1_0``, no non-ASCII digits), else SloshModelError."""
    if isinstance(value, str) and not NUMBER.fullmatch(value.strip()):
        raise SloshModelError(f"{where}: {value!r} is not a number")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise SloshModelError(f"{where}: {value!r} is not a number") from None


def joint_updates(joints, settings, source: str = "") -> dict[str, dict[str, tuple]]:
    """``{name: value}`` (names not rpm, parsed or text) -> ``{joint: {param: (x, y, z)}}`` for
    :meth:`SloshModel.with_joint_params`, starting from the joints' current values."""
    names = parse_names([n.text if isinstance(n, Name) else n for n in settings], joints, source)
    current = {j.name: {p: list(getattr(j, p)) for p in PARAMS} for j in joints}
    out: dict[str, dict[str, tuple]] = {}
    for name, value in zip(names, settings.values()):
        if name.is_rpm:
            raise SloshModelError(f"{source + ': ' if source else ''}rpm is a spin rate, not a model "
                                  "parameter: give it to the study or time_constant")
        vals = axis_values(value, name, source)
        for j in name.joints:
            triple = current[j][name.param]
            for a, v in zip(name.axes, vals):
                triple[AXES.index(a)] = v
            out.setdefault(j, {})[name.param] = tuple(triple)
    return out


def split_rpm(settings: dict, default_rpm: float) -> tuple[dict, float]:
    """``settings`` without ``rpm``, and the rpm (``settings["rpm"]`` if given, else ``default_rpm``)."""
    rest = {k: v for k, v in settings.items() if (k.text if isinstance(k, Name) else k) != RPM}
    rpm = next((v for k, v in settings.items() if (k.text if isinstance(k, Name) else k) == RPM), default_rpm)
    return rest, float(rpm)


def parse_assignment(item: str, flag: str = "--set") -> tuple[str, str]:
    """``"NAME=VALUE"`` -> (NAME, VALUE) text, else SloshModelError in the flag's words."""
    key, sep, value = str(item).partition("=")
    if not sep or not key.strip() or not value.strip():
        raise SloshModelError(f"{flag} {item!r}: expected NAME=VALUE with NAME {SYNTAX}")
    return key.strip(), value.strip()
