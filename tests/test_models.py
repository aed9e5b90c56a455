"""Bundled models: what the builder writes, and mass properties against the paper's totals.

The URDF files carry 12 significant digits, so totals are checked to 1e-10 relative.
"""
import numpy as np
import pytest

import slosh_pin as sp
from slosh_pin import stacks
from slosh_pin.spin import stack_axes


@pytest.mark.parametrize("name", sorted(stacks.BUNDLED))
def test_committed_file_is_what_the_builder_writes(name):
    assert sp.models.path(name).read_text() == stacks.BUNDLED[name]()


def test_registry_lists_every_bundled_model():
    assert sp.models.names() == sorted(stacks.BUNDLED)


@pytest.mark.parametrize("name", ["triana_pendulum", "triana_slug"])
def test_triana_stack_totals(name):
    ax = stack_axes(sp.load(name))
    assert ax.mass == pytest.approx(2989.0, rel=1e-10)
    assert ax.com == pytest.approx([0, 0, 0.55613], abs=1e-10)
    assert ax.i_spin == pytest.approx(575.4170, rel=1e-10)
    assert ax.i_transverse == pytest.approx((1843.5195, 1843.5195), rel=1e-10)
    assert ax.prolate and np.allclose(ax.spin, [0, 0, 1])


def test_triana_pendulum_geometry():
    """Pivot h1 below the tank centre, bob L2 below the pivot, fixed mass at h0: every paper number."""
    sm = sp.load("triana_pendulum")
    jid = sm.joint("tank_pivot").joint_id
    pivot = sm.model.jointPlacements[jid].translation
    assert pivot == pytest.approx([0, 0, 1.47617 - 0.06854], abs=1e-10)
    bob = sm.model.inertias[jid]
    assert bob.mass == pytest.approx(49.44) and bob.lever == pytest.approx([0, 0, -0.1126])
    assert np.diag(bob.inertia) == pytest.approx([0, 0, 1.0281 * 49.44 / 145])
    assert sm.joint("tank_pivot").stiffness == (54.74, 54.74, 0.0)
    assert sm.joint("tank_pivot").damping == (4.569,) * 3
    # propellant CM unchanged at 0.25846 m below the tank centre (paper's remark on h0)
    prop_cm = (49.44 * (pivot[2] - 0.1126) + 95.56 * (1.47617 - 0.29847)) / 145
    assert 1.47617 - prop_cm == pytest.approx(0.25846, abs=2e-5)


@pytest.mark.parametrize("name, i_spin, i_t", [("fuse_prefire", 885, 4602), ("fuse_burnout", 546, 2096),
                                                ("fuse_separation", 500, 1450)])
def test_fuse_inertias(name, i_spin, i_t):
    ax = stack_axes(sp.load(name))
    assert ax.i_spin == pytest.approx(i_spin, rel=1e-10)
    assert ax.i_transverse == pytest.approx((i_t, i_t), rel=1e-10)


def test_fuse_slug_inertia_from_houghton():
    assert stacks.fuse_slug_inertia() == pytest.approx(0.853, abs=5e-4)


def test_models_load_from_any_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert sp.load("triana_slug").slosh[0].name == "slug_pivot"
