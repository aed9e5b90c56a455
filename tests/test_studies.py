"""Studies on a multi-tank design (issue 13): the parameter language, tied tanks, the worst case, the
affine fast path against the full path, Monte Carlo sampling, sensitivities against finite differences.

The three-tank spinner: two identical pendulum tanks off the spin axis (pivots at x = +-0.45 m,
pointing radially outward, so the neutral pose is a relative equilibrium) and an on-axis slug.
"""
import math

import numpy as np
import pytest

import slosh_pin as sp
from slosh_pin import SloshModelError
from slosh_pin.builder import Pendulum, Slug, core_for_totals, write_urdf
from slosh_pin.sensitivity import CENTRAL, EXACT, _central
from slosh_pin.studies.evaluate import Study
from slosh_pin.studies.sampling import parse_distribution
from slosh_pin.studies.sweep import minimum


def three_tank_urdf() -> str:
    tanks = [Pendulum(f"pivot_{s}", f"pend_{s}", (sign * 0.45, 0, 1.40), (sign * 0.10, 0, 0), 20.0,
                      (0.15, 0, 0), (40.0, 40.0, 0.0), (3.0, 3.0, 3.0)) for s, sign in (("px", 1), ("mx", -1))]
    tanks.append(Slug("slug_pivot", "slug", (0, 0, 0.55), 60.0, 2.0, 6.0))
    core = core_for_totals("core", 2900.0, (0, 0, 0.55), (1800.0, 1800.0, 600.0), tanks)
    return write_urdf("three_tank", core, tanks)


@pytest.fixture(scope="module")
def three_tank(tmp_path_factory):
    path = tmp_path_factory.mktemp("three_tank") / "three_tank.urdf"
    path.write_text(three_tank_urdf())
    return sp.load(path)


def tied(sm, c):
    """The hand loop's model: both pendulum tanks at damping c, set joint by joint (no glob)."""
    return sm.with_params(pivot_px_damping=c, pivot_mx_damping=c)


@pytest.fixture(scope="module")
def hand_loop_worst(three_tank):
    """The true worst tied damping by a plain loop: a fine grid, then a golden-section polish."""
    from scipy.optimize import minimize_scalar
    cs = np.geomspace(1.0, 40.0, 80)
    taus = [sp.time_constant(tied(three_tank, c), 60).tau_s for c in cs]
    i = int(np.argmin(taus))
    res = minimize_scalar(lambda c: sp.time_constant(tied(three_tank, c), 60).tau_s,
                          bounds=(cs[i - 1], cs[i + 1]), method="bounded", options={"xatol": 1e-6})
    return res.x, res.fun


def test_the_language(three_tank, triana_pendulum):
    sm = three_tank.set("pivot_*.damping", 7.0)
    assert [j.damping for j in sm.slosh] == [(7.0,) * 3, (7.0,) * 3, (6.0,) * 3]
    sm = three_tank.set({"pivot_px.stiffness.xy": "1,2", "pivot_mx.damping.z": 9})
    assert sm.joint("pivot_px").stiffness == (1.0, 2.0, 0.0) and sm.joint("pivot_mx").damping == (3, 3, 9)
    with pytest.raises(SloshModelError, match="slug_pivot.*damping=\\(6, 6, 9\\).*free to turn"):
        three_tank.set("slug_pivot.damping.z", 9)  # a free slug's damper has no axes (tests/test_urdf_convention.py)
    # the old keyword spelling is the same thing
    assert triana_pendulum.with_params(tank_pivot_damping=3.0).slosh == triana_pendulum.set(
        "tank_pivot.damping", 3.0).slosh
    for name, match in (("tank_*.damping", "no slosh joint matches 'tank_\\*'.*pivot_px, pivot_mx, slug"),
                        ("pivot_px.mass", "PARAM stiffness or damping"), ("pivot_px.damping.xq", "axes")):
        with pytest.raises(SloshModelError, match=match):
            three_tank.set(name, 1.0)
    with pytest.raises(SloshModelError, match="both set pivot_px.damping.x"):
        three_tank.set({"pivot_*.damping": 1.0, "pivot_px.damping.x": 2.0})
    with pytest.raises(SloshModelError, match="give one value or two"):
        three_tank.set("pivot_px.damping.xy", (1, 2, 3))


def test_tied_sweep_and_worst_find_the_true_worst_case(three_tank, hand_loop_worst):
    c_hand, tau_hand = hand_loop_worst
    grid = sp.sweep(three_tank, {"pivot_*.damping": "1:40:30:log"}, workers=1)
    best_grid = minimum(grid)
    assert best_grid["tau_s"] == pytest.approx(tau_hand, rel=5e-3)
    worst = sp.worst_case(three_tank, {"pivot_*.damping": "1:40:log"})
    assert worst.tau_s == pytest.approx(tau_hand, rel=5e-3)
    assert worst.tau_s <= best_grid["tau_s"] and worst.on_bound == []
    assert worst.params["pivot_*.damping"] == pytest.approx(c_hand, rel=1e-2)
    # one tank alone is far too optimistic (issue 13's 37%): the tie matters
    alone = minimum(sp.sweep(three_tank, {"pivot_px.damping": "1:40:30:log"}, workers=1))
    assert alone["tau_s"] > 1.05 * tau_hand


def test_worst_over_two_free_tanks_ties_them_itself(three_tank, hand_loop_worst):
    """Searching both dampings independently lands on equal dampings: the symmetric worst case."""
    worst = sp.worst_case(three_tank, {"pivot_px.damping": "1:40:log", "pivot_mx.damping": "1:40:log"})
    assert worst.tau_s == pytest.approx(hand_loop_worst[1], rel=5e-3)
    assert worst.params["pivot_px.damping"] == pytest.approx(worst.params["pivot_mx.damping"], rel=0.02)
    edge = sp.worst_case(three_tank, {"pivot_*.damping": "1:8"})  # tau falls all the way to c = 8
    assert edge.on_bound == ["pivot_*.damping"] and edge.params["pivot_*.damping"] == pytest.approx(8.0)
    assert set(edge.as_json()) == {"tau_s", "params", "rpm", "evaluations", "on_bound"}


@pytest.mark.parametrize("names", [["pivot_*.damping", "pivot_*.stiffness.xy"], ["slug_pivot.damping"]])
def test_fast_path_is_the_full_path(three_tank, names):
    """The affine state matrix (no new ABA derivatives per point) gives the full path's answers."""
    fast, full = Study(three_tank, names), Study(three_tank, names, fast=False)
    rng = np.random.default_rng(3)
    for values in rng.uniform(0.5, 60.0, size=(12, len(names))):
        a, b = fast.run(values), full.run(values)
        assert a["error"] == b["error"] == ""
        assert a["tau_s"] == pytest.approx(b["tau_s"], rel=1e-9)
        assert a["frequency_rad_s"] == pytest.approx(b["frequency_rad_s"], rel=1e-9)
        # the rounding bound of tau travels too (it was NaN on fast rows): the same matrix, the same bound
        assert 0 < a["tau_err_s"] < 1e-6 * abs(a["tau_s"]) and a["tau_err_s"] == pytest.approx(b["tau_err_s"], rel=1e-3)
    assert len(fast._cache) == 1 and fast._cache[(60.0, ())] is not None  # one equilibrium served all


def test_fast_path_hands_tipping_points_to_the_full_path(triana_pendulum):
    """Below k_c = 9.88 N m/rad the on-axis pendulum tips: those points take the full path (deflected)."""
    names = ["tank_pivot.stiffness.xy"]
    fast, full = Study(triana_pendulum, names), Study(triana_pendulum, names, fast=False)
    for k in (4.0, 9.0, 12.0, 54.74):
        a, b = fast.run([k]), full.run([k])
        assert a["tau_s"] == pytest.approx(b["tau_s"], rel=1e-9)
        assert (a["deflection_deg"] > 1.0) == (k < 9.88) and a["deflection_deg"] == b["deflection_deg"]


def test_sweep_over_any_number_of_names(three_tank):
    rows = sp.sweep(three_tank, {"pivot_*.damping": [2.0, 8.0], "slug_pivot.damping": [3.0, 9.0],
                                 "rpm": [55.0, 65.0]}, workers=1)
    assert len(rows) == 8
    for r in rows[::3]:
        sm = three_tank.set({"pivot_*.damping": r["pivot_*.damping"], "slug_pivot.damping": r["slug_pivot.damping"]})
        assert r["tau_s"] == pytest.approx(sp.time_constant(sm, r["rpm"]).tau_s, rel=1e-9)
    assert {"tau_s", "tau_err_s", "frequency_rad_s", "deflection_deg", "error"} <= set(rows[0])
    with pytest.raises(SloshModelError, match="both set rpm"):
        sp.sweep(three_tank, {"rpm": [60.0]}, fixed={"rpm": 50.0})
    with pytest.raises(SloshModelError, match="at least one finite value"):
        sp.sweep(three_tank, {"rpm": []})
    with pytest.raises(SloshModelError, match="beyond the limit of 100.*about .* h at .* ms a point"):
        sp.sweep(three_tank, {"rpm": "50:70:11", "pivot_*.damping": "1:9:11"}, max_points=100)
    for bad in (0, -3, 1.5):
        with pytest.raises(SloshModelError, match="workers"):
            sp.sweep(three_tank, {"rpm": [60.0]}, workers=bad)


def test_simulate_options_reach_the_points(triana_slug):
    """--nutation-deg reached no point before (issue 13): a simulate sweep equals time_constant."""
    opts = {"nutation_deg": 20.0, "duration": 120.0}
    row = sp.sweep(triana_slug, {"rpm": [60.0]}, method="simulate", workers=1, **opts)[0]
    ref = sp.time_constant(triana_slug, 60.0, "simulate", **opts)
    assert row["tau_s"] == ref.tau_s and row["error"] == ""
    other = sp.sweep(triana_slug, {"rpm": [60.0]}, method="simulate", workers=1, duration=120.0)[0]
    assert other["tau_s"] != row["tau_s"]


def test_monte_carlo_is_seeded_and_draws_its_distributions(triana_pendulum):
    vary = {"tank_pivot.damping": "1:20:log", "tank_pivot.stiffness.xy": "normal:54.74:8:40:70"}
    a = sp.sample(triana_pendulum, vary, 64, seed=5, workers=1)
    again = sp.sample(triana_pendulum, vary, 64, seed=5, workers=1)
    assert [(r["tank_pivot.damping"], r["tau_s"]) for r in a] == [(r["tank_pivot.damping"], r["tau_s"]) for r in again]
    b = sp.sample(triana_pendulum, vary, 64, seed=6, workers=1)
    assert [r["tank_pivot.damping"] for r in a] != [r["tank_pivot.damping"] for r in b]
    c = np.array([r["tank_pivot.damping"] for r in a])
    k = np.array([r["tank_pivot.stiffness.xy"] for r in a])
    assert 1.0 <= c.min() and c.max() <= 20.0 and 40.0 <= k.min() and k.max() <= 70.0
    # log-uniform: half the points below the geometric mean; the normal's mean near 54.74
    assert abs(np.mean(c < math.sqrt(20.0)) - 0.5) < 0.05 and abs(np.mean(k) - 54.74) < 1.5
    for r in a[::20]:
        sm = triana_pendulum.set({"tank_pivot.damping": r["tank_pivot.damping"],
                                  "tank_pivot.stiffness.xy": r["tank_pivot.stiffness.xy"]})
        assert r["tau_s"] == pytest.approx(sp.time_constant(sm, 60).tau_s, rel=1e-9)
    lhs = sp.sample(triana_pendulum, {"tank_pivot.damping": "1:20"}, 10, sampler="lhs", workers=1)
    assert sorted(int((r["tank_pivot.damping"] - 1) / 1.9) for r in lhs) == list(range(10))  # one a stratum
    for bad in ("1:0", "normal:5:0", "0:3:log", "gauss:1:2"):
        with pytest.raises(SloshModelError, match="distribution"):
            parse_distribution(bad)


@pytest.mark.parametrize("model, setting", [
    ("triana_pendulum", {}), ("triana_slug", {}), ("three_tank", {}),
    ("triana_pendulum", {"tank_pivot.stiffness.xy": 5.0}),   # tipped: the equilibrium moves with K
])
def test_sensitivities_agree_with_central_differences(model, setting, three_tank, request):
    sm = three_tank if model == "three_tank" else request.getfixturevalue(model)
    sm = sm.set(setting) if setting else sm
    s = sp.sensitivities(sm, 60.0)
    assert set(s.values) == {f"{j.name}.{p}" for j in sm.slosh for p in ("stiffness", "damping")} | {"rpm"}
    for name, value in s.values.items():
        if s.methods[name] == EXACT:  # the eigenvector formula against differences of the whole thing
            assert value == pytest.approx(_central(sm, 60.0, name), rel=1e-2, abs=1e-9 * abs(s.tau_s))
    deflected = bool(setting)
    assert (s.methods["tank_pivot.stiffness"] == CENTRAL) == deflected if model == "triana_pendulum" else True
    assert s.methods["rpm"] == CENTRAL
