"""The bad-input catalogue (issue 5): every kind of bad input fails with a SloshModelError whose
message names the file, the element and the value (and the CLI exits 2 with one line, no traceback);
and the relative-equilibrium requirement: an off-axis slosh body pulled out of its neutral pose by the
spin is put where it really sits (Newton on the steady-spin conditions), checked against an
independent derivation and against the full nonlinear dynamics.
"""
import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import brentq

import slosh_pin as sp
from slosh_pin import SloshModelError, builder, cli
from slosh_pin.equilibrium import relative_equilibrium

CORE = ('<link name="core"><inertial><origin xyz="0 0 0.5"/><mass value="1000"/>'
        '<inertia ixx="500" iyy="500" izz="200" ixy="0" ixz="0" iyz="0"/></inertial></link>')
BOB = ('<link name="bob"><inertial><origin xyz="0 0 -0.1"/><mass value="20"/>'
       '<inertia ixx="0" iyy="0" izz="0.1"/></inertial></link>')
PIVOT = ('<joint name="tank_pivot" type="floating"><parent link="core"/><child link="bob"/>'
         '<origin xyz="0 0 1.2"/></joint>')
SLOSH = '<slosh joint="tank_pivot" model="pendulum" stiffness="50" damping="4"/>'
GOOD = CORE + BOB + PIVOT + SLOSH


def link(name, mass="10", inertia='ixx="1" iyy="1" izz="1"', origin=""):
    return (f'<link name="{name}"><inertial>{origin}<mass value="{mass}"/><inertia {inertia}/>'
            '</inertial></link>')


def fixed(name, parent, child, xyz="0 0 1"):
    return (f'<joint name="{name}" type="fixed"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}"/></joint>')


def write(tmp_path, text, name="m.urdf"):
    p = tmp_path / name
    p.write_text(text)
    return p


def robot(body):
    return f'<?xml version="1.0"?><robot name="t">{body}</robot>'


def load_error(path) -> str:
    with pytest.raises(SloshModelError) as e:
        sp.load(path)
    msg = str(e.value)
    assert str(path) in msg, msg   # every loader message names the file
    assert "Traceback" not in msg
    return msg


def test_good_model_loads(tmp_path):
    """The baseline every case below breaks in one way."""
    sm = sp.load(write(tmp_path, robot(GOOD)))
    assert sm.model.nv == 9 and np.isfinite(sp.time_constant(sm, 60).tau_s)


# --- the file itself ------------------------------------------------------------------------------

def test_missing_file(tmp_path):
    msg = load_error(tmp_path / "nowhere.urdf")
    assert "no such file" in msg


def test_directory_is_not_a_file(tmp_path):
    d = tmp_path / "dir.urdf"
    d.mkdir()
    assert "no such file" in load_error(d)


def test_not_xml(tmp_path):
    msg = load_error(write(tmp_path, "this is not <xml"))
    assert "not valid XML" in msg and "line 1" in msg


def test_binary_garbage(tmp_path):
    p = tmp_path / "bin.urdf"
    p.write_bytes(bytes(range(256)))
    assert "not valid XML" in load_error(p)


def test_xml_but_not_urdf(tmp_path):
    msg = load_error(write(tmp_path, '<?xml version="1.0"?><sdf version="1.6"><model/></sdf>'))
    assert "not URDF" in msg and "<sdf>" in msg and "<robot>" in msg


def test_urdf_with_no_links(tmp_path):
    assert "no <link>" in load_error(write(tmp_path, robot("")))


# --- links and mass properties --------------------------------------------------------------------

CASES = {
    # id: (URDF body, substrings every one of which the message must contain)
    "link without name": ('<link><inertial><mass value="1"/></inertial></link>', ["<link> without a name"]),
    "link twice": (CORE + CORE, ["'core'", "defined twice"]),
    "core without inertial": ('<link name="core"/>', ["'core'", "no <inertial>"]),
    "slosh body without inertial": (CORE + '<link name="bob"/>' + PIVOT + SLOSH, ["'bob'", "no <inertial>"]),
    "mass missing": (CORE.replace('<mass value="1000"/>', ""), ["'core'", "<mass value=...>"]),
    "mass negative": (CORE.replace('"1000"', '"-5"'), ["'core'", "mass='-5'", "> 0 kg"]),
    "mass zero": (CORE.replace('"1000"', '"0"'), ["'core'", "mass='0'", "> 0 kg"]),
    "mass NaN": (CORE.replace('"1000"', '"nan"'), ["'core'", "mass", "'nan'", "not finite"]),
    "mass inf": (CORE.replace('"1000"', '"inf"'), ["'core'", "mass", "'inf'", "not finite"]),
    "mass overflows to inf": (CORE.replace('"1000"', '"1e999"'), ["'core'", "mass", "'1e999'", "not finite"]),
    "mass not a number": (CORE.replace('"1000"', '"heavy"'), ["'core'", "mass", "'heavy'", "not a number"]),
    "mass two numbers": (CORE.replace('"1000"', '"1 2"'), ["'core'", "mass", "'1 2'", "expected 1"]),
    "inertia element missing": (CORE.replace('<inertia ixx="500" iyy="500" izz="200" ixy="0" ixz="0" iyz="0"/>',
                                             ""), ["'core'", "no <inertia", "point mass"]),
    "inertia izz missing": (CORE.replace(' izz="200"', ""), ["'core'", "izz missing"]),
    "inertia NaN": (CORE.replace('izz="200"', 'izz="NaN"'), ["'core'", "izz", "'NaN'", "not finite"]),
    "inertia not positive semi-definite": (CORE.replace('izz="200"', 'izz="-200"'),
                                           ["'core'", "not positive semi-definite", "-200"]),
    "inertia indefinite by its products": (CORE.replace('ixy="0"', 'ixy="600"'),
                                           ["'core'", "not positive semi-definite", "-100"]),
    "core violates the triangle inequality": (CORE.replace('izz="200"', 'izz="1200"'),
                                              ["'core'", "triangle inequality", "1200 > 500 + 500"]),
    "fixed mass violates the triangle inequality": (
        CORE + link("m3", inertia='ixx="0" iyy="0" izz="0.5"') + fixed("m3_mount", "core", "m3"),
        ["'m3'", "triangle inequality", "0.5 > 0 + 0"]),
    "slug violates nothing but is singular": (
        CORE + link("slug", inertia='ixx="0" iyy="0" izz="0"')
        + PIVOT.replace('"bob"', '"slug"') + SLOSH.replace("pendulum", "slug"),
        ["tank_pivot", "'slug'", "about its pivot", "singular", "0, 0, 0"]),
    "point-mass pendulum with no moment about its arm": (
        CORE + BOB.replace('izz="0.1"', 'izz="0"') + PIVOT + SLOSH,
        ["tank_pivot", "'bob'", "about its pivot", "singular", "0, 0.2, 0.2", "about its arm"]),
    "core with no inertia": (CORE.replace('ixx="500" iyy="500" izz="200"', 'ixx="0" iyy="0" izz="0"'),
                             ["core body", "'core'", "about its CM", "singular"]),
    "mass properties overflow": (CORE.replace('"1000"', '"1e300"').replace('xyz="0 0 0.5"', 'xyz="0 0 1e300"'),
                                 ["'core'", "overflow"]),
    "inertia components overflow": (CORE.replace('izz="200"', 'izz="1e300"').replace('ixx="500"', 'ixx="1e300"')
                                    .replace('ixy="0"', 'ixy="1e300"'), ["'core'", "overflow"]),
    # --- joints
    "joint type revolute": (CORE + BOB + PIVOT.replace("floating", "revolute"),
                            ["'tank_pivot'", "type='revolute'", "'fixed'", "'floating'"]),
    "joint without name": (CORE + link("m3") + fixed("", "core", "m3"), ["<joint> without a name"]),
    "joint twice": (CORE + link("m3") + link("m4") + fixed("j", "core", "m3") + fixed("j", "core", "m4"),
                    ["'j'", "defined twice"]),
    "joint named root": (CORE + link("m3") + fixed("root", "core", "m3"), ["'root'", "reserved"]),
    "joint child missing": (CORE + fixed("j", "core", "ghost"), ["'j'", "<child link='ghost'>", "no such link"]),
    "joint without parent": (CORE + link("m3") + '<joint name="j" type="fixed"><child link="m3"/></joint>',
                             ["'j'", "<parent link=None>", "no such link"]),
    "link its own parent": (CORE + link("m3") + fixed("j", "m3", "m3"), ["'j'", "'m3'", "its own parent"]),
    "link with two parents": (CORE + link("m3") + link("m4") + fixed("a", "core", "m3") + fixed("b", "m4", "m3"),
                              ["'m3'", "child of two joints"]),
    "two root links": (CORE + link("loose"), ["one root link", "'core'", "'loose'"]),
    "cycle not connected to the root": (CORE + link("a") + link("b") + fixed("ab", "a", "b") + fixed("ba", "b", "a"),
                                        ["'a'", "'b'", "not connected to the root", "'core'"]),
    "origin with two numbers": (CORE + link("m3") + fixed("j", "core", "m3", xyz="0 1"),
                                ["joint 'j'/origin xyz", "'0 1'", "expected 3"]),
    "origin not a number": (CORE + link("m3") + fixed("j", "core", "m3", xyz="0 one 2"),
                            ["joint 'j'/origin xyz", "'0 one 2'", "not a number"]),
    "floating joint without slosh": (CORE + BOB + PIVOT, ["floating joint 'tank_pivot'", "no <slosh"]),
    # --- <slosh>
    "slosh unknown model": (CORE + BOB + PIVOT + SLOSH.replace("pendulum", "bathtub"),
                            ["<slosh joint='tank_pivot'>", "model='bathtub'", "pendulum", "slug"]),
    "slosh model missing": (CORE + BOB + PIVOT + SLOSH.replace(' model="pendulum"', ""),
                            ["<slosh joint='tank_pivot'>", "model=None"]),
    "slosh without joint attribute": (CORE + BOB + PIVOT + SLOSH + '<slosh model="slug" damping="1"/>',
                                      ["<slosh>", "no joint="]),
    "slosh naming no joint": (CORE + BOB + PIVOT + SLOSH + SLOSH.replace("tank_pivot", "nowhere"),
                              ["<slosh joint='nowhere'>", "no such joint"]),
    "slosh on a fixed joint": (CORE + link("m3") + fixed("m3_mount", "core", "m3")
                               + SLOSH.replace("tank_pivot", "m3_mount"),
                               ["<slosh joint='m3_mount'>", "'fixed'", "must be 'floating'"]),
    "slosh twice": (GOOD + SLOSH, ["<slosh joint='tank_pivot'>", "twice"]),
    "slosh misspelt attribute": (CORE + BOB + PIVOT + SLOSH.replace("stiffness=", "stifness="),
                                 ["<slosh joint='tank_pivot'>", "unknown attribute 'stifness'"]),
    "stiffness two values": (CORE + BOB + PIVOT + SLOSH.replace('stiffness="50"', 'stiffness="50 50"'),
                             ["<slosh joint='tank_pivot'> stiffness", "'50 50'", "one value or three", "got 2"]),
    "damping four values": (CORE + BOB + PIVOT + SLOSH.replace('damping="4"', 'damping="1 2 3 4"'),
                            ["<slosh joint='tank_pivot'> damping", "'1 2 3 4'", "got 4"]),
    "stiffness empty": (CORE + BOB + PIVOT + SLOSH.replace('stiffness="50"', 'stiffness=""'),
                        ["<slosh joint='tank_pivot'> stiffness", "''", "got 0"]),
    "stiffness not a number": (CORE + BOB + PIVOT + SLOSH.replace('stiffness="50"', 'stiffness="soft"'),
                               ["<slosh joint='tank_pivot'> stiffness", "'soft'", "not a number"]),
    "damping negative": (CORE + BOB + PIVOT + SLOSH.replace('damping="4"', 'damping="-4"'),
                         ["<slosh joint='tank_pivot'> damping", "'-4'", ">= 0"]),
    "stiffness one negative of three": (CORE + BOB + PIVOT + SLOSH.replace('stiffness="50"', 'stiffness="5 -5 5"'),
                                        ["<slosh joint='tank_pivot'> stiffness", "'5 -5 5'", ">= 0"]),
    "damping NaN": (CORE + BOB + PIVOT + SLOSH.replace('damping="4"', 'damping="nan"'),
                    ["<slosh joint='tank_pivot'> damping", "'nan'", "finite"]),
    "damping missing": (CORE + BOB + PIVOT + SLOSH.replace(' damping="4"', ""),
                        ["<slosh joint='tank_pivot'>", "damping is required"]),
    "slug off its pivot": (CORE + link("slug", origin='<origin xyz="0 0.02 0"/>') + PIVOT.replace('"bob"', '"slug"')
                           + SLOSH.replace("pendulum", "slug"), ["<slosh joint='tank_pivot' model='slug'>", "0.02 m",
                                                                 "at the pivot"]),
    "slug not isotropic": (CORE + link("slug", inertia='ixx="1" iyy="1.2" izz="1"') + PIVOT.replace('"bob"', '"slug"')
                           + SLOSH.replace("pendulum", "slug"), ["<slosh joint='tank_pivot' model='slug'>",
                                                                 "not isotropic", "1.2"]),
    "slug carrying a pendulum": (CORE + link("slug") + PIVOT.replace('"bob"', '"slug"') + SLOSH.replace("pendulum", "slug")
                                 + BOB + PIVOT.replace("tank_pivot", "j2").replace('"core"', '"slug"')
                                 + SLOSH.replace("tank_pivot", "j2"),
                                 ["<slosh joint='tank_pivot' model='slug'>", "cannot carry"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_catalogue(tmp_path, case):
    body, expected = CASES[case]
    msg = load_error(write(tmp_path, robot(body)))
    for part in expected:
        assert part in msg, f"{case}: {part!r} not in {msg!r}"


# --- the point-mass rule --------------------------------------------------------------------------

def test_pendulum_point_mass_is_allowed():
    """The paper's Triana pendulum: transverse moments 0 and Io m2/145 about its axis, which breaks the
    triangle inequality (0.35 > 0 + 0); a pendulum's inertia is a lumped fluid, so it loads."""
    sm = sp.load("triana_pendulum")
    bob = sm.model.inertias[sm.joint("tank_pivot").joint_id]
    moments = np.linalg.eigvalsh(bob.inertia)
    assert moments[2] > moments[0] + moments[1] + 0.3
    assert sp.time_constant(sm, 60).tau_s == pytest.approx(1633.64, abs=0.01)


def test_the_same_inertia_on_a_rigid_link_is_refused(tmp_path):
    """The exemption is for pendulum slosh bodies only: the same tensor fixed to the core is refused."""
    sm = sp.load("triana_pendulum")
    bob = sm.model.inertias[sm.joint("tank_pivot").joint_id].inertia
    body = CORE + link("lump", inertia=f'ixx="0" iyy="0" izz="{float(bob[2, 2])!r}"') + fixed("m", "core", "lump")
    assert "triangle inequality" in load_error(write(tmp_path, robot(body)))


def test_point_masses_on_rigid_links_are_allowed(tmp_path):
    """A point mass (inertia 0) satisfies the triangle inequality (0 <= 0 + 0): fixed masses may be
    points; so may a thin rod (0, 1, 1), a limit of real bodies."""
    body = (CORE + link("pt", inertia='ixx="0" iyy="0" izz="0"') + fixed("a", "core", "pt")
            + link("rod", inertia='ixx="0" iyy="1" izz="1"') + fixed("b", "core", "rod", "0 0 -1"))
    sm = sp.load(write(tmp_path, robot(body)))
    assert sm.model.inertias[1].mass == pytest.approx(1020.0)


def test_long_chain_of_fixed_links_loads(tmp_path):
    """3000 links fixed one to the next (past Python's recursion limit): loads, mass merged."""
    n = 3000
    body = CORE + "".join(link(f"l{i}", mass="1") for i in range(n))
    body += fixed("j0", "core", "l0", "0 0 0.001") + "".join(
        fixed(f"j{i}", f"l{i - 1}", f"l{i}", "0 0 0.001") for i in range(1, n))
    sm = sp.load(write(tmp_path, robot(body)))
    assert sm.model.inertias[1].mass == pytest.approx(1000.0 + n)


# --- arguments of the API -------------------------------------------------------------------------

@pytest.mark.parametrize("rpm", [0, -60, math.nan, math.inf, -math.inf, 1e5, "fast", None])
@pytest.mark.parametrize("call", ["time_constant", "linearize", "simulate"])
def test_bad_rpm(triana_slug, rpm, call):
    with pytest.raises(SloshModelError) as e:
        getattr(sp, call)(triana_slug, rpm)
    msg = str(e.value)
    assert f"rpm={rpm!r}" in msg and triana_slug.source in msg
    assert ("not a number" in msg) if isinstance(rpm, str) or rpm is None else ("< 10000 rpm" in msg)


@pytest.mark.parametrize("kw, expected", [
    ({"dt": 0.0}, "dt=0.0"), ({"dt": -0.01}, "dt=-0.01"), ({"dt": math.nan}, "dt=nan"), ({"dt": "small"}, "dt='small'"),
    ({"duration": 0.0}, "duration=0.0"), ({"duration": math.inf}, "duration=inf"),
    ({"duration": "long"}, "duration='long'"), ({"duration": 1e12, "dt": 0.01}, "more than MAX_STEPS"),
    ({"duration": 1e12}, "GiB of history (more than MAX_HISTORY_BYTES"), ({"duration": 1e7}, "8e+07 samples"),
    ({"integrator": "euler"}, "integrator='euler'"), ({"samples_per_spin": 0}, "samples_per_spin=0"),
    ({"stop_growth": 0.5}, "stop_growth=0.5"), ({"nutation_deg": 95.0}, "nutation_deg=95.0"),
    ({"nutation_deg": math.nan}, "nutation_deg=nan"), ({"nutation_deg": -1.0}, "nutation_deg=-1.0"),
    ({"q0": np.zeros(3), "v0": np.zeros(9)}, "q0: expected 11 numbers, got 3"),
    ({"q0": np.r_[np.zeros(6), 2.0, 0, 0, 0, 1], "v0": np.zeros(9)}, "q0[3:7]: quaternion norm 2"),
    ({"q0": np.r_[np.zeros(6), 1.0, 0, 0, 0, 1], "v0": np.full(9, np.nan)}, "v0: not finite"),
])
def test_bad_simulate_arguments(triana_pendulum, kw, expected):
    with pytest.raises(SloshModelError) as e:
        sp.simulate(triana_pendulum, 60, duration=kw.pop("duration", 1.0), **kw)
    assert expected in str(e.value) and triana_pendulum.source in str(e.value)


def _triaxial(tmp_path, moments, name="triax.urdf"):
    slug = builder.Slug("slug_pivot", "slug", (0, 0, 0), 10.0, 1.0, 2.0)
    core = builder.core_for_totals("core", 1000.0, (0, 0, 0), moments, [slug])
    return sp.load(write(tmp_path, builder.write_urdf("triax", core, [slug]), name))


def test_intermediate_axis_refused(tmp_path):
    """Spin about the intermediate principal axis is unstable with no slosh at all (the tennis-racket
    instability): no slosh time constant, by any method; the message says so."""
    sm = _triaxial(tmp_path, (800.0, 1200.0, 1000.0))
    for call in (lambda: sp.time_constant(sm, 60), lambda: sp.time_constant(sm, 60, "simulate"),
                 lambda: sp.linearize(sm, 60)):
        with pytest.raises(SloshModelError) as e:
            call()
        msg = str(e.value)
        assert "intermediate" in msg and "unstable even without slosh" in msg and "1000" in msg
        assert sm.source in msg


def test_intermediate_axis_really_is_unstable(tmp_path):
    """What the refusal protects: the rigid triaxial spinner (slug damping 0) tumbles within seconds,
    while spin about the minor axis with the same moments is merely coning."""
    sm = _triaxial(tmp_path, (800.0, 1200.0, 1000.0)).with_params(slug_pivot_damping=0.0)
    h = sp.simulate(sm, 60, nutation_deg=0.5, duration=30.0, dt=0.05, stop_growth=None)
    assert h.nutation_deg.max() > 30.0
    ok = _triaxial(tmp_path, (1000.0, 1200.0, 800.0), "ok.urdf").with_params(slug_pivot_damping=0.0)
    h = sp.simulate(ok, 60, nutation_deg=0.5, duration=30.0, dt=0.05, stop_growth=None)
    assert h.nutation_deg.max() < 1.0


@pytest.mark.parametrize("moments", [(1000.0, 1000.0, 1000.0), (1000.0, 1200.0, 1000.0)])
def test_spin_moment_equal_to_a_transverse_one_refused(tmp_path, moments):
    """A sphere-like stack (Is = IT) has no nutation at all: its 'nutation mode' would be a slosh mode
    (it used to report tau = -0.4995 s with a participation of 0.0009)."""
    sm = _triaxial(tmp_path, moments)
    with pytest.raises(SloshModelError) as e:
        sp.time_constant(sm, 60)
    msg = str(e.value)
    assert "equals a transverse moment" in msg and "no nutation" in msg and sm.source in msg


def test_nearly_degenerate_stack_still_answers(tmp_path):
    """Is 1e-6 away from IT is a real (if slow) nutation: a time constant, consistent in sign."""
    assert sp.time_constant(_triaxial(tmp_path, (1000.0, 1000.0, 999.999)), 60).tau_s > 1e6
    assert sp.time_constant(_triaxial(tmp_path, (1000.0, 1000.0, 1000.001), "b.urdf"), 60).tau_s < -1e6


@pytest.mark.parametrize("argv, expected", [
    (["timeconst", "nowhere.urdf"], "no such file"),
    (["timeconst", "triana_slug", "--rpm", "0"], "rpm=0.0"),
    (["timeconst", "triana_slug", "--set", "slug_pivot.damping=-1"], "'-1'"),
    (["timeconst", "triana_slug", "--set", "nope.damping=1"], "'nope'"),
    (["timeconst", "BAD", "--method", "both"], "triangle inequality"),
    (["timeconst", "INTERMEDIATE"], "intermediate"),
])
def test_cli_exit_code_2_one_line(tmp_path, capsys, argv, expected):
    bad = write(tmp_path, robot(CORE.replace('izz="200"', 'izz="1200"')), "bad.urdf")
    inter = _triaxial(tmp_path, (800.0, 1200.0, 1000.0)).source
    argv = [{"BAD": str(bad), "INTERMEDIATE": inter}.get(a, a) for a in argv]
    assert cli.main(argv) == 2
    out = capsys.readouterr()
    assert out.out == "" and out.err.startswith("slosh-pin: error: ")
    assert expected in out.err and out.err.count("\n") == 1 and "Traceback" not in out.err


# --- relative equilibrium of off-axis slosh bodies ------------------------------------------------

W = 2 * math.pi  # 60 rpm


def _stack(tmp_path, tanks, name="eq.urdf", moments=(1800.0, 1800.0, 600.0)):
    core = builder.core_for_totals("core", 3000.0, (0, 0, 0.5), moments, tanks)
    return sp.load(write(tmp_path, builder.write_urdf("eq", core, tanks), name))


def _pendulum(joint, pivot, arm, k=10.0, c=2.0, mass=20.0, inertia=(0.0, 0.0, 0.05)):
    return builder.Pendulum(joint, joint + "_bob", pivot, arm, mass, inertia, (k, k, k), (c, c, c))


def test_symmetric_pair_swings_out_to_the_analytic_angle(tmp_path):
    """Two pendulums hanging along -z from pivots at x = +-r (not radial): the spin swings them out in
    the x-z plane. By symmetry the spin axis stays z, and the angle phi solves the torque balance about
    each pivot (independent derivation, bob inertia (It, It, Ia) about its CM with Ia along the arm):

        k phi = w^2 [ m (r + L sin phi) L cos phi + (It - Ia) sin phi cos phi ]
    """
    r, length, m, k, it, ia = 0.8, 0.15, 20.0, 40.0, 0.01, 0.05
    tanks = [_pendulum("p1", (r, 0, 1.0), (0, 0, -length), k, 2.0, m, (it, it, ia)),
             _pendulum("p2", (-r, 0, 1.0), (0, 0, -length), k, 2.0, m, (it, it, ia))]
    sm = _stack(tmp_path, tanks)
    eq = relative_equilibrium(sm, w=W)
    f = lambda p: k * p - W**2 * (m * (r + length * math.sin(p)) * length * math.cos(p)
                                  + (it - ia) * math.sin(p) * math.cos(p))
    phi = brentq(f, 1e-6, math.pi / 2, xtol=1e-15)
    assert eq.deflected and 20 < math.degrees(phi) < 80
    assert eq.deflection_deg == pytest.approx([math.degrees(phi)] * 2, abs=1e-7)
    # p1 (at +x) turns about -y, p2 about +y: both bobs move outward
    assert eq.deflection[0] == pytest.approx([0, -phi, 0], abs=1e-9)
    assert eq.deflection[1] == pytest.approx([0, phi, 0], abs=1e-9)
    assert eq.axes.spin == pytest.approx([0, 0, 1], abs=1e-12)


@pytest.fixture(scope="module")
def lopsided(tmp_path_factory):
    """One pendulum off the axis, hanging along -z: its swing-out moves the CM and tilts the axis."""
    return _stack(tmp_path_factory.mktemp("eq"), [_pendulum("p1", (0.8, 0, 1.0), (0, 0, -0.15), k=10.0,
                                                             c=20.0, mass=60.0, inertia=(1.0, 1.0, 1.0))])


def test_lopsided_equilibrium_is_steady_in_the_full_dynamics(lopsided):
    """Started at the pose Newton finds, spinning about the deflected stack's principal axis with no
    nutation, the full nonlinear simulation stays put; started at the neutral pose it does not."""
    eq = relative_equilibrium(lopsided, w=W)
    assert eq.deflected and eq.deflection_deg[0] > 60
    tilt = math.degrees(math.acos(eq.axes.spin[2]))
    assert 0.05 < tilt < 1.0  # the principal axis really is re-derived
    assert eq.residual < 1e-12
    h = sp.simulate(lopsided, 60, nutation_deg=0.0, duration=20.0, stop_growth=None)
    swing = np.abs(h.joint_angles[:, 0] - eq.deflection[0]).max()
    assert swing < 1e-7
    assert h.nutation.max() < 1e-8
    # the same stack started from its neutral pose swings by tens of degrees
    q0 = pin.neutral(lopsided.model)
    v0 = sp.spin.steady_spin_velocity(lopsided, sp.stack_axes(lopsided), w=W)
    h = sp.simulate(lopsided, 60, duration=5.0, stop_growth=None, q0=q0, v0=v0)
    assert np.degrees(np.linalg.norm(h.joint_angles[:, 0], axis=1)).max() > 60


def test_lopsided_linear_and_simulated_tau_agree(lopsided):
    """Linearised about the deflected equilibrium, the time constant is what the simulation (started
    there) fits."""
    lin = sp.time_constant(lopsided, 60)
    assert 100 < lin.tau_s < 1000
    sim = sp.time_constant(lopsided, 60, "simulate", duration=60.0)
    assert sim.tau_s == pytest.approx(lin.tau_s, rel=2e-3)  # measured: 4e-5


@pytest.mark.parametrize("spring", ["rotvec", "euler_xyz"])
def test_chord_newton_lands_where_full_newton_would(tmp_path, spring):
    """The search keeps its Hessian between steps (chord Newton): on a stack pulled far from neutral
    (three pendulums hanging along -z at different radii and heights, products of inertia, so every
    joint swings out and the axis tilts), the pose it returns is a relative equilibrium to rounding,
    and a full Newton step from it, with a fresh Hessian, does not move it."""
    from slosh_pin.equilibrium import _Problem
    tanks = [_pendulum("p1", (0.8, 0, 1.0), (0, 0, -0.15), k=30.0, mass=40.0, inertia=(0.02, 0.02, 0.05)),
             _pendulum("p2", (-0.3, 0.5, 0.7), (0.02, 0, -0.2), k=12.0, mass=15.0, inertia=(0.01, 0.03, 0.02)),
             _pendulum("p3", (0.1, -0.6, 1.2), (0, -0.05, -0.1), k=20.0, mass=25.0, inertia=(0.05, 0.05, 0.05))]
    core = builder.core_for_totals("core", 3000.0, (0.02, -0.01, 0.5),
                                   ((1800.0, 60.0, -40.0), (60.0, 1750.0, 30.0), (-40.0, 30.0, 600.0)), tanks)
    text = builder.write_urdf("eq3", core, tanks)
    if spring != "rotvec":
        text = text.replace("<slosh joint=", f'<slosh spring="{spring}" joint=')
    sm = sp.load(write(tmp_path, text, f"eq3_{spring}.urdf"))
    eq = relative_equilibrium(sm, w=W)
    assert eq.deflected and min(eq.deflection_deg) > 10
    assert eq.residual < 1e-11
    prob = _Problem(sm, w=W)
    g = prob.gradient(eq.q)
    step = -np.linalg.solve(prob.hessian(eq.q), g)
    assert np.abs(step).max() < 1e-10  # rad: full Newton agrees with the pose


def test_radial_pendulum_needs_no_search(tmp_path):
    """Pendulums pointing radially outward from pivots at the CM's height, in a symmetric pair: the
    neutral pose is already an equilibrium, used as is (no Newton iteration)."""
    sm0 = _stack(tmp_path, [], "plain.urdf")
    zc = float(sp.stack_axes(sm0).com[2])
    bob = (0.05, 0.0, 0.0)  # a point mass with a moment about its arm (x)
    tanks = [_pendulum("p1", (0.8, 0, zc), (0.15, 0, 0), inertia=bob),
             _pendulum("p2", (-0.8, 0, zc), (-0.15, 0, 0), inertia=bob)]
    eq = relative_equilibrium(_stack(tmp_path, tanks), w=W)
    assert not eq.deflected and eq.residual < 1e-12


def test_bundled_models_are_at_their_neutral_pose():
    for name in sp.models.names():
        eq = relative_equilibrium(sp.load(name), w=W)
        assert not eq.deflected, name


def test_equilibrium_beyond_the_spring_cut_is_refused(tmp_path):
    """A weak-spring pendulum pointing almost at the spin axis is swung round towards pi, where the
    pivot spring's potential (1/2 theta^T K theta, theta the rotation vector) has its cut: refused,
    naming the body and saying why."""
    sm = _stack(tmp_path, [_pendulum("p1", (0.8, 0, 1.0), (-0.15, 0, 0.005), k=0.5)])
    with pytest.raises(SloshModelError) as e:
        sp.time_constant(sm, 60)
    msg = str(e.value)
    assert sm.source in msg and "'p1_bob'" in msg and "joint 'p1'" in msg
    assert "not in relative equilibrium" in msg and "cut" in msg



def _random_stacks(tmp_path):
    """Stacks of benchmark 9's random kinds (products of inertia with a deflected pendulum, off-axis
    slugs, tipping and radial pendulums, oblate, heavily damped bobs): two of each."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import generated
    for kind in generated.KINDS:
        for i in range(2):
            text, rpm = generated.draw(kind, i)
            yield sp.load(write(tmp_path, text, f"{kind}{i}.urdf")), rpm * 2 * math.pi / 60.0


def test_analytic_hessian_equals_differences(tmp_path, triana_pendulum):
    """The effective potential's Hessian from Pinocchio's RNEA and centroidal derivatives (with the spin
    axis' first-order eigenvector derivative) equals central differences of the gradient to 1e-7 of its
    largest entry, at the neutral pose and at random poses 0.3 rad out, on the Triana pendulum and on
    random stacks of every benchmark kind (measured: 1.5e-9, the differences' own error)."""
    from slosh_pin.equilibrium import _Problem
    cases = [(triana_pendulum, W)] + list(_random_stacks(tmp_path))
    worst = 0.0
    for k, (sm, w) in enumerate(cases):
        prob = _Problem(sm, w=w)
        rng = np.random.default_rng(k)
        for scale in (0.0, 0.3):
            q = prob.pose(prob.q0, scale * rng.normal(size=prob.nv - 6))
            fd, an = prob.hessian_differences(q), prob.hessian(q)
            assert np.array_equal(an, an.T)
            worst = max(worst, float(np.abs(an - fd).max() / np.abs(fd).max()))
    assert worst < 1e-7, worst


def test_hessian_near_a_spherical_stack_is_the_differences(tmp_path):
    """Where the spin moment is within SPIN_GAP_RTOL of a transverse one the spin axis' derivative is
    ill-conditioned: the Hessian is then the central differences themselves."""
    from slosh_pin import equilibrium as eqm
    tanks = [_pendulum("p1", (0.8, 0, 1.0), (0, 0, -0.15), k=30.0, mass=40.0, inertia=(0.02, 0.02, 0.05))]
    core = builder.core_for_totals("core", 3000.0, (0.0, 0.0, 0.5), (1000.0, 1000.0, 1000.0), tanks)
    sm = sp.load(write(tmp_path, builder.write_urdf("round", core, tanks), "round.urdf"))
    prob = eqm._Problem(sm, w=W)
    q = prob.pose(prob.q0, np.array([0.1, -0.2, 0.05]))
    lam = sp.stack_axes(sm, q).moments
    gap = min(abs(lam[i] - lam[j]) for i in range(3) for j in range(i))
    assert gap > 0
    prob_far = eqm._Problem(sm, w=W)
    an = prob_far.hessian(q)  # (the gap is a few kg m^2: analytic)
    assert np.abs(an - prob.hessian_differences(q)).max() < 1e-6 * np.abs(an).max()
    old = eqm.SPIN_GAP_RTOL
    try:
        eqm.SPIN_GAP_RTOL = 2 * gap / float(np.abs(lam).max())
        assert np.array_equal(prob.hessian(q), prob.hessian_differences(q))
    finally:
        eqm.SPIN_GAP_RTOL = old
