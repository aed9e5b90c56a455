"""Named views of the state (q/v slices by joint name), as dm_control's ``named.data.qpos['hinge']``."""
import math

import numpy as np
import pinocchio as pin
import pytest

import slosh_pin as sp
from slosh_pin.steady import SteadySpin
from slosh_pin.urdf import ROOT, ROOT_ANGULAR, ROOT_QUATERNION


@pytest.mark.parametrize("name", sp.models.names())
def test_named_views_read_the_state(name):
    """On every bundled model: the views cover q and v exactly once, and through them the initial
    state reads as asked: 1 deg between the spin axis and the angular momentum, joints at rest."""
    sm = sp.load(name)
    nq, nv = sm.model.nq, sm.model.nv
    names = [ROOT] + [j.name for j in sm.slosh]
    assert sorted(i for n in names for i in range(nq)[sm.q_slice(n)]) == list(range(nq))
    assert sorted(i for n in names for i in range(nv)[sm.v_slice(n)]) == list(range(nv))
    spin = SteadySpin.from_rpm(sm, 60)
    q, v = spin.initial_state(1.0)
    for _, s in sm.quaternions:
        assert np.linalg.norm(q[s]) == pytest.approx(1.0, abs=1e-15)
    omega = v[ROOT_ANGULAR]
    assert omega @ spin.axes.spin == pytest.approx(2 * math.pi, rel=1e-12)
    h = spin.axes.inertia @ omega  # joints at rest: the stack's momentum about its CM, root frame
    angle = math.degrees(math.atan2(np.linalg.norm(np.cross(spin.axes.spin, h)), spin.axes.spin @ h))
    assert angle == pytest.approx(1.0, rel=1e-9)
    for j in sm.slosh:
        assert np.abs(v[sm.v_slice(j.name)]).max() == 0.0
        assert np.allclose(pin.Quaternion(q[j.q_slice]).matrix(), np.eye(3))
    assert pin.Quaternion(q[ROOT_QUATERNION]).matrix() == pytest.approx(np.eye(3))


def test_unknown_joint_is_named():
    sm = sp.load("triana_pendulum")
    with pytest.raises(sp.SloshModelError, match="no slosh joint named 'nope'.*tank_pivot"):
        sm.q_slice("nope")
