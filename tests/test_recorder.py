"""The recorder derives its samples in batches and the stops judge each batch row by row: a run must
stop at the same sample, report the same failure and record the same numbers as one sample at a time
(FLUSH_ROWS = 1), and the batch formulas must equal the one-sample ones."""
import importlib

import numpy as np
import pinocchio as pin
import pytest

import slosh_pin as sp
from slosh_pin.dynamics import Dynamics
from slosh_pin.pivot import rotation_vectors, spring_energy
from slosh_pin.spin import nutation_angle

simulate_module = importlib.import_module("slosh_pin.simulate")


def _runs(monkeypatch, fn):
    """fn() with batches of FLUSH_ROWS (the default) and of one row."""
    batched = fn()
    monkeypatch.setattr(simulate_module, "FLUSH_ROWS", 1)
    single = fn()
    monkeypatch.undo()
    return batched, single


def _same(a, b):
    assert len(a.t) == len(b.t)
    for name in ("t", "q", "v", "nutation", "energy", "momentum", "joint_angles", "dissipation"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-13, atol=1e-15, err_msg=name)
    assert a.dt == b.dt


@pytest.mark.parametrize("options", [
    dict(duration=40.0),                                        # rk8, fixed default step, every sample a step end
    dict(duration=40.0, rtol=1e-6, nutation_deg=0.05),          # etd4, samples inside the steps
    dict(duration=3000.0, nutation_deg=5.0, stop_growth=1.5),   # a growth stop between two batches
])
def test_batches_stop_where_single_samples_do(monkeypatch, triana_slug, options):
    a, b = _runs(monkeypatch, lambda: sp.simulate(triana_slug, 60.0, **options))
    _same(a, b)
    if "stop_growth" in options:  # it stopped on the growth, not at the end
        assert a.t[-1] < options["duration"] and a.nutation[-1] / a.nutation[0] > 1.5


def test_time_constant_runs_stop_at_the_same_check(monkeypatch, triana_pendulum):
    a, b = _runs(monkeypatch, lambda: sp.time_constant(triana_pendulum, 60.0, "simulate"))
    assert a.tau_s == pytest.approx(b.tau_s, rel=1e-12) and len(a.detail[1].t) == len(b.detail[1].t)


def test_a_failure_is_reported_at_the_same_step(monkeypatch, triana_pendulum):
    """An energy rise at step 1 (dt far above the stable step) is reported there, not at the later step
    whose state is no longer finite, although its batch is judged only then."""
    def run():
        with pytest.raises(sp.SloshModelError) as e:
            sp.simulate(triana_pendulum, 60, duration=100.0, dt=1.0)
        return str(e.value)
    a, b = _runs(monkeypatch, run)
    assert a == b and "step 1 of 100" in a and "energy rose" in a


def test_batch_formulas_equal_the_single_sample_ones(triana_pendulum):
    """The recorder's array formulas against the one-state functions: Pinocchio's rotation matrix for
    the nutation angle, rotation_vectors and spring_energy for the joints, on swung-out random states."""
    sm = triana_pendulum
    model = sm.model
    rng = np.random.default_rng(2)
    rec = simulate_module._Recorder(sm, Dynamics(sm), np.array([0.0, 0.0, 1.0]), 20, 6.28, "rk8", (0.0, 0.0))
    states = [(pin.integrate(model, pin.neutral(model), rng.normal(size=model.nv)), rng.normal(size=model.nv))
              for _ in range(12)]
    for i, (q, v) in enumerate(states):
        rec.record(0.1 * i, q, v, i, 0.1 * i, 0.1, 0.1)
    rec.derive(0, 5)
    rec.derive(5, 12)
    dyn = Dynamics(sm)
    for i, (q, v) in enumerate(states):
        hg = pin.computeCentroidalMomentum(model, dyn.data, q, v)
        rot = dyn.base_rotation(q)
        assert rec.nut[i] == pytest.approx(nutation_angle(rot.T @ hg.angular, np.array([0, 0, 1.0])), abs=1e-13)
        theta = rotation_vectors(dyn.pivots, q)
        np.testing.assert_allclose(rec.th[i], theta, atol=1e-13)
        energy = float(pin.computeKineticEnergy(model, dyn.data, q, v)) + spring_energy(dyn.pivots, q, theta)
        assert rec.e[i] == pytest.approx(energy, rel=1e-13)
        np.testing.assert_allclose(rec.h[i], hg.angular, rtol=1e-13)


def test_an_energy_rise_inside_a_batch_is_measured_from_the_rows_before_it(monkeypatch, triana_pendulum):
    """A one-sample rise of 1.5x ENERGY_RTOL over the sample before it, written into recorded row J's
    energy: the same failure, from the same minimum, whether the batch holds one row or 32 (an
    independent review found the batch's own earlier rows left out of the minimum: a rise after a dip
    then went unreported, or was measured from the run's start)."""
    ref = sp.simulate(triana_pendulum, 60, duration=20.0)
    derive = simulate_module._Recorder.derive
    for row in (2, 20, 31):
        bump = ref.energy[row - 1] - ref.energy[row] + 1.5e-6 * abs(ref.energy[0])

        def glitch(self, a, b, row=row, bump=bump):
            derive(self, a, b)
            if a <= row < b:
                self.e[row] += bump

        def run():
            with pytest.raises(sp.SloshModelError) as e:
                sp.simulate(triana_pendulum, 60, duration=20.0)
            return str(e.value)
        monkeypatch.setattr(simulate_module._Recorder, "derive", glitch)
        batched = run()
        monkeypatch.setattr(simulate_module, "FLUSH_ROWS", 1)
        single = run()
        monkeypatch.undo()
        assert batched == single
        assert f"energy rose from {ref.energy[row - 1]:.12g} J (t = {ref.t[row - 1]:.6g} s)" in batched
        assert "1.5e-06 of E(0)" in batched


def test_a_stop_rule_is_first_asked_after_the_first_step(triana_slug):
    """A rule that accepts at once (fewest samples 1) stops a run after its first step, never on the
    start alone: two samples and the step taken."""
    def stop(history):
        return True
    stop.min_samples = 1
    h = sp.simulate(triana_slug, 60.0, duration=50.0, stop=stop)
    assert len(h.t) == 2 and h.dt > 0


@pytest.mark.parametrize("options", [dict(dt=1e-2, integrator="rk8"), dict(rtol=1e-6, integrator="etd4")])
def test_a_run_of_no_step_still_records_its_start(triana_pendulum, options):
    """A duration below half the first step ends the clock at once: the start is the whole history, and
    its energy, momentum and nutation are the start state's own (an independent review: with the start
    judged only with a first batch, they came back as uninitialised memory)."""
    h = sp.simulate(triana_pendulum, 60.0, duration=1e-12, nutation_deg=1.0, **options)
    dyn = Dynamics(triana_pendulum)
    assert len(h.t) == 1
    assert h.energy[0] == pytest.approx(dyn.energy(h.q[0], h.v[0]), rel=1e-14)
    np.testing.assert_allclose(h.momentum[0], dyn.momentum(h.q[0], h.v[0])[1], rtol=1e-14, atol=1e-12)
    assert h.nutation[0] == pytest.approx(np.radians(1.0), rel=1e-6)


@pytest.mark.parametrize("integrator, cls", [("rk8", "AdaptiveRKMK"), ("etd4", "ETD4")])
@pytest.mark.parametrize("failing", [1, 5])
def test_a_step_failing_before_the_first_batch_reports_its_own_step(monkeypatch, triana_pendulum, integrator,
                                                                    cls, failing):
    """An error-controlled step that raises before any batch was judged is reported with the step it
    was (its size, its end time), not the start's first guess, which the first batch's judge sets on its
    way (an independent review: "dt = 0.0272864 s", a step the run never took)."""
    from slosh_pin import expint, integrate
    owner = getattr(integrate if cls == "AdaptiveRKMK" else expint, cls)
    real, taken = owner.step, []

    def step(self, q, v, h, *args, **kwargs):
        taken.append(h)
        if len(taken) == failing:
            raise RuntimeError("forced")
        return real(self, q, v, h, *args, **kwargs)
    monkeypatch.setattr(owner, "step", step)
    with pytest.raises(sp.SloshModelError) as e:
        sp.simulate(triana_pendulum, 60.0, duration=200.0, integrator=integrator, rtol=1e-6)
    assert f"dt = {taken[-1]:.6g} s" in str(e.value) and "RuntimeError: forced" in str(e.value)


def test_row_bytes_is_what_the_recorder_allocates(triana_pendulum, tmp_path):
    """The up-front size refusal (MAX_HISTORY_BYTES) reads _Recorder.row_bytes: it must equal the bytes
    per sample of every array _Recorder.__init__ allocates (a two-joint stack and the one-joint Triana)."""
    from slosh_pin import builder
    tanks = [builder.Pendulum(f"p{i}", f"b{i}", (0.2 * i, 0.0, 0.3), (0.0, 0.0, -0.2), 10.0, (0.1, 0.1, 0.02),
                              (20.0, 20.0, 5.0), (1.0, 1.0, 1.0)) for i in range(2)]
    path = tmp_path / "two.urdf"
    path.write_text(builder.write_urdf("two", builder.RigidPart("core", 500.0, (0, 0, 0), (300.0, 290.0, 200.0)),
                                       tanks))
    for sm in (triana_pendulum, sp.load(path)):
        dyn = Dynamics(sm)
        rows = 17
        rec = simulate_module._Recorder(sm, dyn, np.array([0.0, 0.0, 1.0]), rows, 6.28, "rk8", (0.0, 0.0))
        arrays, seen = [], set()
        for value in vars(rec).values():
            if isinstance(value, np.ndarray) and value.ndim >= 1 and len(value) == rows:
                base = value if value.base is None else value.base  # views of one allocation count once
                if id(base) not in seen:
                    seen.add(id(base))
                    arrays.append(base)
        per_row = sum(a.nbytes for a in arrays) // rows
        assert per_row == simulate_module._Recorder.row_bytes(sm.model.nq, sm.model.nv, dyn.pivots.n)
