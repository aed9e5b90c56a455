"""The URDF convention of issue 2, section 2: what loads, and the errors (each naming file, element,
value)."""
import re

import numpy as np
import pytest

import slosh_pin as sp
from slosh_pin import SloshModelError

CORE = """<link name="core"><inertial><origin xyz="0 0 0.5"/><mass value="1000"/>
  <inertia ixx="500" iyy="500" izz="200" ixy="0" ixz="0" iyz="0"/></inertial></link>"""
BOB = """<link name="bob"><inertial><origin xyz="0 0 -0.1"/><mass value="20"/>
  <inertia ixx="0" iyy="0" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>"""
PIVOT = """<joint name="tank_pivot" type="floating"><parent link="core"/><child link="bob"/>
  <origin xyz="0 0 1.2"/></joint>"""


def urdf(tmp_path, body, name="m.urdf"):
    p = tmp_path / name
    p.write_text(f'<?xml version="1.0"?><robot name="t">{body}</robot>')
    return p


def error(path) -> str:
    with pytest.raises(SloshModelError) as e:
        sp.load(path)
    msg = str(e.value)
    assert str(path) in msg  # every message names the file
    return msg


def test_pendulum_loads_as_spherical_joint(tmp_path):
    p = urdf(tmp_path, CORE + BOB + PIVOT +
             '<slosh joint="tank_pivot" model="pendulum" stiffness="1 2 3" damping="4"/>')
    sm = sp.load(p)
    assert sm.model.nq == 7 + 4 and sm.model.nv == 6 + 3
    assert sm.model.joints[2].shortname() == "JointModelSpherical"
    assert sm.model.jointPlacements[2].translation == pytest.approx([0, 0, 1.2])
    j = sm.joint("tank_pivot")
    assert j.stiffness == (1.0, 2.0, 3.0) and j.damping == (4.0, 4.0, 4.0)


def test_omitted_stiffness_is_zero(tmp_path):
    p = urdf(tmp_path, CORE + BOB + PIVOT + '<slosh joint="tank_pivot" model="pendulum" damping="4"/>')
    assert sp.load(p).joint("tank_pivot").stiffness == (0.0, 0.0, 0.0)


def test_fixed_joint_merges_mass(tmp_path):
    fixed = ('<link name="m3"><inertial><mass value="50"/><inertia ixx="1" iyy="1" izz="1"/></inertial>'
             '</link><joint name="m3_mount" type="fixed"><parent link="core"/><child link="m3"/>'
             '<origin xyz="0 0 1"/></joint>')
    sm = sp.load(urdf(tmp_path, CORE + fixed))
    assert sm.model.nv == 6
    assert sm.model.inertias[1].mass == pytest.approx(1050.0)
    assert sm.model.inertias[1].lever == pytest.approx([0, 0, (1000 * 0.5 + 50) / 1050])
    assert "m3" in [f.name for f in sm.model.frames]


def test_floating_joint_without_slosh(tmp_path):
    msg = error(urdf(tmp_path, CORE + BOB + PIVOT))
    assert "tank_pivot" in msg and "<slosh" in msg


def test_slosh_naming_no_joint(tmp_path):
    msg = error(urdf(tmp_path, CORE + BOB + PIVOT + '<slosh joint="tank_pivot" model="pendulum" damping="1"/>'
                     '<slosh joint="nowhere" model="pendulum" damping="1"/>'))
    assert "'nowhere'" in msg and "no such joint" in msg


@pytest.mark.parametrize("attr, value", [("damping", "-1"), ("stiffness", "nan"), ("damping", "inf"),
                                         ("stiffness", "1 -2 3")])
def test_negative_or_non_finite_values(tmp_path, attr, value):
    other = "damping" if attr == "stiffness" else "stiffness"
    msg = error(urdf(tmp_path, CORE + BOB + PIVOT +
                     f'<slosh joint="tank_pivot" model="pendulum" {attr}="{value}" {other}="1"/>'))
    assert attr in msg and value in msg and "tank_pivot" in msg


def test_missing_inertial_on_slosh_body(tmp_path):
    bare = '<link name="bob"/>'
    msg = error(urdf(tmp_path, CORE + bare + PIVOT + '<slosh joint="tank_pivot" model="pendulum" damping="1"/>'))
    assert "'bob'" in msg and "inertial" in msg


def test_missing_inertial_on_core(tmp_path):
    msg = error(urdf(tmp_path, '<link name="core"/>'))
    assert "'core'" in msg and "inertial" in msg


def test_slug_off_pivot(tmp_path):
    slug = ('<link name="slug"><inertial><origin xyz="0 0 0.01"/><mass value="10"/>'
            '<inertia ixx="1" iyy="1" izz="1"/></inertial></link>')
    joint = PIVOT.replace("tank_pivot", "slug_pivot").replace('"bob"', '"slug"')
    msg = error(urdf(tmp_path, CORE + slug + joint + '<slosh joint="slug_pivot" model="slug" damping="1"/>'))
    assert "slug_pivot" in msg and re.search(r"0\.01\b", msg)


def test_slug_not_isotropic(tmp_path):
    slug = ('<link name="slug"><inertial><mass value="10"/>'
            '<inertia ixx="1" iyy="1" izz="1.5"/></inertial></link>')
    joint = PIVOT.replace("tank_pivot", "slug_pivot").replace('"bob"', '"slug"')
    msg = error(urdf(tmp_path, CORE + slug + joint + '<slosh joint="slug_pivot" model="slug" damping="1"/>'))
    assert "slug_pivot" in msg and "isotropic" in msg and "1.5" in msg


def test_with_params_validates(triana_pendulum):
    with pytest.raises(SloshModelError, match="nope"):
        triana_pendulum.with_joint_params({"nope": {"damping": 1.0}})
    with pytest.raises(SloshModelError, match="-3"):
        triana_pendulum.with_params(tank_pivot_damping=-3)
    with pytest.raises(SloshModelError, match="three"):
        triana_pendulum.with_params(tank_pivot_stiffness=(1.0, 2.0))
    assert triana_pendulum.with_params(tank_pivot_damping=7).joint("tank_pivot").damping == (7.0,) * 3
    # the original is untouched
    assert triana_pendulum.joint("tank_pivot").damping == (4.569,) * 3
    assert np.isfinite(sp.time_constant(triana_pendulum, 60).tau_s)


SLUG = ('<link name="slug"><inertial><mass value="10"/>'
        '<inertia ixx="1" iyy="1" izz="1"/></inertial></link>')
SLUG_PIVOT = PIVOT.replace("tank_pivot", "slug_pivot").replace('"bob"', '"slug"')


def test_slug_per_axis_damping_refused(tmp_path):
    """A free slug's damper acts in its own frame, which turns with it: per-axis values are refused,
    naming the file, the joint and the values."""
    msg = error(urdf(tmp_path, CORE + SLUG + SLUG_PIVOT +
                     '<slosh joint="slug_pivot" model="slug" damping="1 2 3"/>'))
    assert "slug_pivot" in msg and "(1, 2, 3)" in msg and "one damping value" in msg


def test_slug_per_axis_damping_refused_when_set(triana_slug):
    with pytest.raises(SloshModelError, match=r"slug_pivot.*\(5, 14.3836, 14.3836\)") as e:
        triana_slug.set("slug_pivot.damping.x", 5.0)
    assert str(triana_slug.source) in str(e.value)
    assert triana_slug.set("slug_pivot.damping", 5.0).joint("slug_pivot").damping == (5.0, 5.0, 5.0)


def test_per_axis_damping_on_a_sphere_follows_its_free_axes(tmp_path, triana_slug):
    """The rule is about the body, not its label: a sphere about its pivot declared as a pendulum is
    checked too; with one free axis, equal damping on the two axes a turn about it mixes is allowed;
    taking a spring away is checked as setting a damping is; values equal to rounding are one value."""
    msg = error(urdf(tmp_path, CORE + SLUG + SLUG_PIVOT +
                     '<slosh joint="slug_pivot" model="pendulum" damping="1 2 3"/>'))
    assert "model='pendulum'" in msg and "(1, 2, 3)" in msg
    held_xy = triana_slug.set({"slug_pivot.stiffness.xy": 10.0, "slug_pivot.damping": "5 5 30"})
    assert held_xy.joint("slug_pivot").damping == (5.0, 5.0, 30.0)
    with pytest.raises(SloshModelError, match=r"free to turn about z .* mixes its x and y damping"):
        triana_slug.set({"slug_pivot.stiffness.xy": 10.0, "slug_pivot.damping": "5 6 30"})
    held = triana_slug.set({"slug_pivot.stiffness": 10.0, "slug_pivot.damping": "5 6 30"})
    with pytest.raises(SloshModelError, match=r"\(5, 6, 30\)"):
        held.set("slug_pivot.stiffness", 0.0)
    assert triana_slug.set("slug_pivot.damping", (2.0, 2.0, 2.0 * (1 + 1e-12))).joint("slug_pivot").damping[2] > 2.0


def test_sprung_slug_may_have_per_axis_damping(tmp_path):
    """A spring on every axis holds the slug near its joint frame: per-axis damping there means something."""
    sm = sp.load(urdf(tmp_path, CORE + SLUG + SLUG_PIVOT +
                      '<slosh joint="slug_pivot" model="slug" stiffness="10 20 30" damping="1 2 3"/>'))
    assert sm.joint("slug_pivot").damping == (1.0, 2.0, 3.0)


def test_free_slug_time_constant_is_frame_free_only_with_one_damping(tmp_path):
    """Why the refusal: turning a free slug's joint frame (an isotropic sphere about its centre) leaves
    the physics, and the time constant, unchanged with one damping value; with per-axis values (set here
    behind the loader's back) the time constant follows the arbitrary frame."""
    import dataclasses
    text = open(sp.load("triana_slug").source).read()
    iso, aniso = [], []
    for i, rpy in enumerate(("0 0 0", "0.7 0.3 0", "1.5 0 0.4")):
        t = re.sub(r'(<joint name="slug_pivot".*?<origin xyz="[^"]*") rpy="[^"]*"', rf'\1 rpy="{rpy}"', text,
                   flags=re.S)
        p = tmp_path / f"s{i}.urdf"
        p.write_text(t)
        sm = sp.load(p)
        iso.append(sp.time_constant(sm, 60, "linear").tau_s)
        j = sm.slosh[0]
        turned = dataclasses.replace(sm, slosh=(dataclasses.replace(j, damping=(5.0, 14.38, 30.0)),))
        aniso.append(sp.time_constant(turned, 60, "linear").tau_s)
    assert max(iso) - min(iso) < 1e-9 * iso[0]
    assert iso[0] == pytest.approx(116.368, abs=1e-3)  # London's slug, as in the README's table
    assert max(aniso) - min(aniso) > 0.1 * iso[0]  # 104-122 s: the frame decides
