"""Fuzzing the URDF / <slosh> loader (issue 5): any input either loads or raises SloshModelError; no
crash, hang or other exception. Whatever loads must also linearise to a finite answer or refuse with a
SloshModelError (a file that loads and then produces a Pinocchio traceback or a NaN is a loader bug).

Inputs are hypothesis-generated: structured URDF-like XML (links, joints, <slosh> elements, inertials,
origins, drawn from pools of valid, borderline and garbage names and values), the same text mutated at
the byte level, and raw bytes. Every input that ever crashed the loader is kept in REGRESSIONS below.

Profiles: quick (CI, bounded: a few hundred inputs, seconds) and deep (``HYPOTHESIS_PROFILE=deep``:
tens of thousands, random, with the example database).
"""
import math
import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, note, settings
from hypothesis import strategies as st

import slosh_pin as sp
from slosh_pin import SloshModelError

DEEP = os.environ.get("HYPOTHESIS_PROFILE", "quick") == "deep"


def profile(quick: int, deep: int):
    """The deadline is the hang detector: an input takes milliseconds (the slowest, a Newton search for
    the equilibrium of a 3-body stack, ~0.1 s), so 10 s means something loops."""
    return settings(max_examples=deep if DEEP else quick, deadline=10_000, derandomize=not DEEP,
                    database=settings.default.database if DEEP else None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
                    print_blob=True)


_DIR = Path(tempfile.mkdtemp(prefix="slosh_fuzz_"))


def check(data: bytes):
    """The property: load, then linearise; only SloshModelError may come out."""
    path = _DIR / "fuzz.urdf"
    path.write_bytes(data)
    try:
        sm = sp.load_urdf(path)
    except SloshModelError as e:
        assert str(path) in str(e)
        return "refused"
    try:
        tc = sp.time_constant(sm, 60.0)
    except SloshModelError:
        return "loaded, refused"
    assert math.isfinite(tc.frequency_rad_s) and not math.isnan(tc.tau_s)
    return "loaded, linearised"


# --- structured XML ------------------------------------------------------------------------------

NAMES = ["core", "bob", "slug", "m3", "tank", "", "root", "a b", "ünï", "bob"]
JOINT_NAMES = ["tank_pivot", "j1", "slug_pivot", "root", "", "j1"]

number = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(-10, 10).map(lambda x: f"{x:.6g}"),
    st.sampled_from(["0", "-0", "1", "-1", "1e-300", "1e300", "1e400", "nan", "inf", "-inf", "1_0",
                     "0x10", "", " ", "abc", "1,2", "١", "1e", "--1", "+.5", "∞"]))
vector = st.one_of(st.lists(number, min_size=0, max_size=4).map(" ".join), number)


def maybe(strategy):
    return st.one_of(st.none(), strategy)


@st.composite
def origin(draw):
    e = ET.Element("origin")
    for key in ("xyz", "rpy"):
        v = draw(maybe(vector))
        if v is not None:
            e.set(key, v)
    return e


@st.composite
def inertial(draw):
    e = ET.Element("inertial")
    if draw(st.booleans()):
        e.append(draw(origin()))
    if draw(st.integers(0, 5)):
        m = ET.SubElement(e, "mass")
        v = draw(maybe(number))
        if v is not None:
            m.set("value", v)
    if draw(st.integers(0, 5)):
        i = ET.SubElement(e, "inertia")
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            v = draw(maybe(st.one_of(number, st.floats(0, 5).map(repr))))
            if v is not None:
                i.set(key, v)
    return e


@st.composite
def link(draw):
    e = ET.Element("link")
    name = draw(maybe(st.sampled_from(NAMES)))
    if name is not None:
        e.set("name", name)
    if draw(st.integers(0, 4)):
        e.append(draw(inertial()))
    return e


@st.composite
def joint(draw):
    e = ET.Element("joint")
    for key, pool in (("name", JOINT_NAMES), ("type", ["fixed", "floating", "revolute", "", "FLOATING"])):
        v = draw(maybe(st.sampled_from(pool)))
        if v is not None:
            e.set(key, v)
    for role in ("parent", "child"):
        if draw(st.integers(0, 6)):
            r = ET.SubElement(e, role)
            v = draw(maybe(st.sampled_from(NAMES)))
            if v is not None:
                r.set("link", v)
    if draw(st.booleans()):
        e.append(draw(origin()))
    return e


@st.composite
def slosh(draw):
    e = ET.Element("slosh")
    for key, strat in (("joint", st.sampled_from(JOINT_NAMES)),
                       ("model", st.sampled_from(["pendulum", "slug", "Pendulum", ""])),
                       ("stiffness", vector), ("damping", vector),
                       ("stifness", number)):
        present = draw(st.integers(0, 9)) == 0 if key == "stifness" else draw(st.integers(0, 4)) > 0
        if present:
            e.set(key, draw(strat))
    return e


@st.composite
def urdf_tree(draw):
    root = ET.Element(draw(st.sampled_from(["robot"] * 8 + ["sdf", "Robot"])))
    root.set("name", "fuzz")
    parts = draw(st.lists(st.one_of(link(), joint(), slosh(), st.builds(ET.Element, st.just("junk"))),
                          max_size=10))
    for p in parts:
        root.append(p)
    return root


@st.composite
def plausible(draw):
    """Mostly-valid models: a core carrying pendulums, slugs and fixed masses (chains allowed) with
    random mass properties, pivots and springs; now and then one value is corrupted. About half load."""
    num = st.floats(-2, 2).map(lambda x: f"{x:.4g}")
    pos = st.floats(0.01, 50).map(lambda x: f"{x:.4g}")
    root = ET.Element("robot", name="plausible")

    def add_link(name, kind):
        lk = ET.SubElement(root, "link", name=name)
        inl = ET.SubElement(lk, "inertial")
        if kind == "slug":
            ET.SubElement(inl, "origin", xyz="0 0 0")
            i = draw(pos)
            d = [i, i, i]
        else:
            ET.SubElement(inl, "origin", xyz=" ".join(draw(num) for _ in range(3)),
                          rpy=" ".join(draw(num) for _ in range(3)))
            a, b = draw(st.floats(0, 50)), draw(st.floats(0, 50))
            c = draw(st.floats(abs(a - b), a + b)) if kind != "pendulum" else draw(st.floats(0, 50))
            d = [f"{x:.6g}" for x in (a, b, c)]
        ET.SubElement(inl, "mass", value=draw(pos))
        ET.SubElement(inl, "inertia", ixx=d[0], iyy=d[1], izz=d[2], ixy="0", ixz="0", iyz="0")

    add_link("core", "core")
    for i in range(draw(st.integers(0, 3))):
        kind = draw(st.sampled_from(["pendulum", "slug", "fixed"]))
        add_link(f"b{i}", kind)
        j = ET.SubElement(root, "joint", name=f"j{i}", type="fixed" if kind == "fixed" else "floating")
        ET.SubElement(j, "parent", link=draw(st.sampled_from(["core"] + [f"b{k}" for k in range(i)])))
        ET.SubElement(j, "child", link=f"b{i}")
        ET.SubElement(j, "origin", xyz=" ".join(draw(num) for _ in range(3)))
        if kind != "fixed":
            ET.SubElement(root, "slosh", joint=f"j{i}", model=kind, stiffness=draw(pos), damping=draw(pos))
    if draw(st.integers(0, 9)) == 0:  # corrupt one attribute
        elems = [e for e in root.iter() if e.attrib]
        e = elems[draw(st.integers(0, len(elems) - 1))]
        key = draw(st.sampled_from(sorted(e.attrib)))
        e.set(key, draw(number))
    return root


def serialise(tree) -> bytes:
    return b'<?xml version="1.0"?>\n' + ET.tostring(tree, encoding="utf-8")


def probe(data: bytes) -> None:
    """check(data), with the input noted (shown on failure) and the outcome counted (statistics)."""
    note(data.decode("utf-8", "replace"))
    event(check(data))


@profile(quick=300, deep=30000)
@given(urdf_tree())
def test_fuzz_structured(tree):
    probe(serialise(tree))


@profile(quick=60, deep=5000)
@given(plausible())
def test_fuzz_plausible(tree):
    probe(serialise(tree))


@profile(quick=200, deep=20000)
@given(urdf_tree(), st.lists(st.tuples(st.integers(0, 10_000), st.binary(max_size=4)), max_size=4))
def test_fuzz_mutated_bytes(tree, edits):
    data = bytearray(serialise(tree))
    for pos, blob in edits:
        pos %= max(1, len(data))
        data[pos:pos + len(blob)] = blob
    probe(bytes(data))


@profile(quick=100, deep=10000)
@given(st.binary(max_size=300))
def test_fuzz_raw_bytes(data):
    assert check(data) == "refused"


# --- every input that ever crashed the loader -----------------------------------------------------

def _chain(n):
    links = "".join(f'<link name="l{i}"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1"/>'
                    "</inertial></link>" for i in range(n))
    joints = "".join(f'<joint name="j{i}" type="fixed"><parent link="l{i}"/><child link="l{i + 1}"/></joint>'
                     for i in range(n - 1))
    return f'<?xml version="1.0"?><robot name="chain">{links}{joints}</robot>'


#: Found by these generators against the first loader (commit ea1db5c), which accepted each of them and
#: then crashed or answered silently wrong further on; now each is refused at load with a message.
REGRESSIONS = {
    # LinAlgError in linearize: a 1e300 kg core with no <inertia> (then read as zero)
    "no inertia, huge mass": ('<?xml version="1.0"?>\n<robot name="fuzz"><link name="core"><inertial>'
                              '<mass value="1e300" /></inertial></link><junk /></robot>', "no <inertia"),
    # ZeroDivisionError in linearize: a core with a zero principal moment
    "core with a zero moment": (
        '<?xml version="1.0"?>\n<robot name="0.0"><link name="core"><inertial><origin xyz="0.2865 -1.128 '
        '2.137e-117" rpy="-1.128 0 0" /><mass value="0.01" /><inertia ixx="0" iyy="39.0732" izz="39.0732" '
        'ixy="0" ixz="0" iyz="0" /></inertial></link></robot>', "rotational inertia is singular"),
    # RecursionError: the loader walked the tree recursively (now: loads, iteratively)
    "chain of 3000 fixed links": (_chain(3000), None),
    # silently dropped: two links joined to each other only, not to the core
    "cycle off the root": (
        '<?xml version="1.0"?><robot name="c"><link name="core"><inertial><mass value="1"/><inertia ixx="1" '
        'iyy="1" izz="1"/></inertial></link><link name="a"/><link name="b"/><joint name="ab" type="fixed">'
        '<parent link="a"/><child link="b"/></joint><joint name="ba" type="fixed"><parent link="b"/>'
        '<child link="a"/></joint></robot>', "not connected to the root"),
}


#: Found by the deep profile of test_fuzz_plausible (session 2): loaded (the moments are positive and
#: not singular relative to each other) but crashed in linearize, where their products underflow; now a
#: SloshModelError from linearize.
DENORMAL = ('<?xml version="1.0"?>\n<robot name="plausible"><link name="core"><inertial><origin xyz="0 {y} 0" '
            'rpy="1 0 0" /><mass value="{m}" /><inertia ixx="1.11254e-308" iyy="2.22507e-313" izz="1.11252e-308" '
            'ixy="0" ixz="0" iyz="0" /></inertial></link></robot>')
LINEARISE_REGRESSIONS = {
    "denormal moments, ZeroDivisionError": DENORMAL.format(y=1.281, m=5),
    "denormal moments, singular Gram matrix": DENORMAL.format(y=1.25, m=1),
}


@pytest.mark.parametrize("case", sorted(LINEARISE_REGRESSIONS))
def test_linearise_regression(case):
    assert check(LINEARISE_REGRESSIONS[case].encode()) == "loaded, refused"
    sm = sp.load_urdf(_DIR / "fuzz.urdf")
    with pytest.raises(SloshModelError, match="out of any physical range"):
        sp.time_constant(sm, 60.0)


@pytest.mark.parametrize("case", sorted(REGRESSIONS))
def test_regression(case):
    text, message = REGRESSIONS[case]
    outcome = check(text.encode())
    if message is None:
        assert outcome.startswith("loaded")
    else:
        assert outcome == "refused"
        with pytest.raises(SloshModelError, match=message):
            sp.load_urdf(_DIR / "fuzz.urdf")


def test_fuzz_reaches_every_outcome():
    """The generators are not vacuous: between them they produce inputs refused at load, inputs that
    load and are refused later, and inputs that load and linearise."""
    from hypothesis import Phase
    seen = set()

    @settings(max_examples=150, database=None, derandomize=True, deadline=None, phases=[Phase.generate])
    @given(plausible())
    def run(tree):
        seen.add(check(serialise(tree)))
    run()
    assert seen == {"refused", "loaded, refused", "loaded, linearised"}
