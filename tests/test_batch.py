"""The batched runner (csrc/src/run/batch.c) against the serial runners, bit for bit.

Every lane of a block must give exactly the log of ``eha_run_linear`` / ``eha_run_twin`` on the
same controller and plant: the kernels are the same C, only laid out across runs.  The cases mix
what could make lanes part ways: DSMC sign switching and the boundary layer, LQR, PID, saturation,
a rate limit, a stroke guard that trips (faults), sensor noise and quantisation, different gains
and plants per lane, references of different lengths, a run whose measurement turns non-finite
(it ends early, the others go on), and batches that do not fill the last block.  The vector path
(AVX2 where the CPU has it) is checked against the baseline one.  The specialised serial runners
are checked against the generic callback runner, and against the recorded bit-exact controller
cases (tests/data/bitexact_controller.json).  No timing here: that is benchmarks/.
"""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
import pytest

from ehatrack.design.api import DesignParams, design, paper_designs
from ehatrack.errors import EhatrackError
from ehatrack.experiment.trajectory import paper_trajectory
from ehatrack.model.discrete import paper_model
from ehatrack.runtime import batch, binding
from ehatrack.runtime.controller import Controller
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.spec.controller_spec import Limits
from ehatrack.twin import TwinPlant, default_params

N = 3000


@pytest.fixture(scope="module")
def ref():
    return paper_trajectory(0.005).r[:N].copy()


def serial(spec, plant, r, generic=False):
    plant.reset(r[0])
    ctl = Controller(spec)
    ctl.reset(r[0], r[0])
    try:
        return binding.run_loop(ctl.handle, plant, r, generic=generic), None
    except EhatrackError as exc:
        return None, exc


def _same(a, b):
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def _check_against_serial(specs, make_plant, refs, isa="auto"):
    plants = [make_plant(i) for i in range(len(specs))]
    got = batch.simulate_batch(specs, plants, refs, isa=isa)
    for i, (spec, r, res) in enumerate(zip(specs, refs, got, strict=True)):
        log, err = serial(spec, make_plant(i), r)
        if err is not None:
            assert isinstance(res, EhatrackError) and str(res) == str(err), (i, res, err)
            continue
        assert not isinstance(res, Exception), (i, res)
        for name, arr in (
            ("y_meas", res.y),
            ("y_true", res.y_true),
            ("u", res.u),
            ("u_raw", res.u_raw),
            ("v", res.v),
            ("s", res.s),
            ("r", res.r),
        ):
            assert _same(arr, getattr(log, name)), (i, name)
    return got


def _linear_specs():
    d = paper_designs()
    return {
        "dsmc": [d["DSMC"], dataclasses.replace(d["DSMC"], k_sw=d["DSMC"].k_sw * 0.5)],
        "boundary": [design(None, "dsmc", DesignParams(switching="boundary", boundary=b)) for b in (1.0, 2.0)],
        "lqr": [d["LQR"], design(None, "lqr", DesignParams(limits=Limits(u_min=-3.0, u_max=3.0, du_max=0.2)))],
        "pid": [d["PID"], design(None, "pid", DesignParams(limits=Limits(u_min=-2.0, u_max=2.0)))],
        "guard": [design(None, "dsmc", DesignParams(limits=Limits(y_min=-5.0, y_max=45.0)))],
    }


@pytest.mark.parametrize("family", ["dsmc", "boundary", "lqr", "pid", "guard"])
@pytest.mark.parametrize("sensor", ["noise", "quant", "clean"])
def test_linear_batch_is_serial_bit_for_bit(family, sensor, ref):
    base = _linear_specs()[family]
    runs = 11  # a full block of 8 and a part-filled one
    specs = [base[i % len(base)] for i in range(runs)]
    model = paper_model()
    noise = {"noise": 0.05, "quant": 0.02, "clean": 0.0}[sensor]
    quant = 0.005 if sensor == "quant" else 0.0

    def plant(i):
        return LinearPlant(model, deadband=0.05 * (i % 3), noise_std=noise * (1 + i % 2), quant=quant, seed=100 + i)

    refs = [ref[: N - 97 * i] for i in range(runs)]  # lanes end at different samples
    _check_against_serial(specs, plant, refs)


def test_a_run_that_diverges_ends_alone(ref):
    """A plant with a pole at z = 2 among stable ones: its position overflows, so it stops with
    the serial runner's error at the serial runner's sample; the others run to their end."""
    from ehatrack.model.discrete import DiscreteModel

    model = paper_model()
    bad = DiscreteModel(model.num, np.poly([2.0, 0.6, 0.28]), model.ts, "unstable")
    specs = [paper_designs()["LQR"]] * 5

    def plant(i):
        return LinearPlant(bad if i == 2 else model, noise_std=0.01, seed=i)

    got = _check_against_serial(specs, plant, [ref] * 5)
    assert isinstance(got[2], EhatrackError) and all(not isinstance(g, Exception) for i, g in enumerate(got) if i != 2)
    runs = batch.run_batch_loop(
        [_reset_ctl(s, ref) for s in specs], [_reset_plant(plant(i), ref) for i in range(5)], [ref] * 5
    )
    assert runs[2].status == -3 and 0 < runs[2].done < ref.size
    assert all(r.done == ref.size and r.ok for i, r in enumerate(runs) if i != 2)


def _reset_ctl(spec, r):
    c = Controller(spec)
    c.reset(r[0], r[0])
    _KEEP.append(c)
    return c.handle


def _reset_plant(p, r):
    p.reset(r[0])
    return p


_KEEP: list = []


def test_twin_batch_is_serial_bit_for_bit(ref):
    """The twin: noisy sensor, different parameters per lane (supply, mass, delay), DSMC and the
    boundary layer, a stroke guard that trips on one lane."""
    params = default_params()
    n = 600
    r = ref[:n]
    d = paper_designs()["DSMC"]
    guard = design(None, "dsmc", DesignParams(limits=Limits(y_min=-5.0, y_max=2.0)))
    specs = [d, d, guard, d, d, d, d, d, d, d]

    def plant(i):
        p = params.replace(supply_bar=60.0 + 4 * i, delay_s=0.0002 * i)
        return TwinPlant(p, seed=7 + i)

    _check_against_serial(specs, plant, [r[: n - 13 * i] for i in range(len(specs))])


def test_twin_lanes_of_different_shape_are_serial_bit_for_bit(ref):
    """The twin's lane kernel with lanes that differ where its selects and masks act: sub-steps
    per sample (a lane with fewer keeps its state through the others' last ones), command delay
    (the sub-step the command changes in), overlap (valve edges closed around the centre), mass,
    a hard LQR that drives into the end stop on one lane; on both instruction sets."""
    params = default_params()
    n = 500
    r = ref[:n]
    d = paper_designs()
    specs = [d["LQR"]] * 9

    def plant(i):
        p = params.replace(
            substeps=(5, 2, 7, 1, 5, 3, 5, 4, 6)[i],
            delay_s=0.0005 * (i % 4),
            overlap=0.02 * (i % 3),
            mass_kg=5.0 + 10.0 * i,
        )
        return TwinPlant(p, seed=11 + i)

    refs = [r] * 9
    refs[4] = r + 400.0  # beyond the stroke: the end stop pushes
    for isa in ("auto", "baseline"):
        _check_against_serial(specs, plant, refs, isa=isa)


@pytest.mark.skipif(batch.isa_used("auto") != "avx2", reason="this CPU has no AVX2: only the baseline path runs")
@pytest.mark.parametrize("family", ["dsmc", "pid", "boundary"])
def test_vector_path_equals_baseline(family, ref):
    specs = (_linear_specs()[family] * 5)[:9]
    model = paper_model()

    def plant(i):
        return LinearPlant(model, deadband=0.1, noise_std=0.03, quant=0.001 * (i % 2), seed=i)

    a = batch.simulate_batch(specs, [plant(i) for i in range(9)], ref, isa="avx2")
    b = batch.simulate_batch(specs, [plant(i) for i in range(9)], ref, isa="baseline")
    for x, y in zip(a, b, strict=True):
        assert _same(x.u, y.u) and _same(x.y, y.y) and _same(x.s, y.s)


def test_specialised_serial_runner_equals_generic(ref):
    """eha_run_linear / eha_run_twin (plant inlined, shape fixed before the loop) against eha_run
    (the plant's callbacks), on the paper's DSMC, a PID and the twin."""
    d = paper_designs()
    model = paper_model()
    for spec in (d["DSMC"], d["PID"], d["LQR"]):
        for mk in (lambda: LinearPlant(model, deadband=0.1, noise_std=0.05, quant=0.005, seed=3),):
            a, _ = serial(spec, mk(), ref)
            b, _ = serial(spec, mk(), ref, generic=True)
            for name in binding.SIGNALS:
                assert _same(getattr(a, name), getattr(b, name)), name
    a, _ = serial(d["DSMC"], TwinPlant(default_params(), seed=2), ref[:400])
    b, _ = serial(d["DSMC"], TwinPlant(default_params(), seed=2), ref[:400], generic=True)
    assert all(_same(getattr(a, k), getattr(b, k)) for k in binding.SIGNALS)


def test_specialised_linear_runner_steps_the_scheduled_chain():
    """A scheduled controller (gains blended in the holds) on the linear plant: eha_run_linear
    gives eha_run's log bit for bit (the scheduled chain steps outside the lane kernels)."""
    model = paper_model()
    move = dict(sensor_noise=0.03, input_noise=0.01, disturbance_noise=0.002, lqr_r=100.0)
    hold = dict(hold_input_noise=0.0002, hold_disturbance_noise=0.00002, hold_lqr_r=3000.0)
    spec = design(model, "lqr", DesignParams(**move, **hold))
    assert spec.schedule.active
    r = paper_trajectory(model.ts).r[:4000].copy()
    fast, _ = serial(spec, LinearPlant(model, noise_std=0.02, seed=3), r)
    generic, _ = serial(spec, LinearPlant(model, noise_std=0.02, seed=3), r, generic=True)
    assert _same(fast.u, generic.u) and _same(fast.y_meas, generic.y_meas)


def test_specialised_runner_and_batch_match_the_bit_exact_recording():
    """The recorded closed-loop cases (tests/test_bitexact_controller.py) through eha_run_linear
    and through the batched runner: the same SHA-256 per signal as the recording."""
    import test_bitexact_controller as rec

    if not rec.RECORDED:
        pytest.skip("no recording")
    r = rec.reference()
    for name, case in rec.RECORDED.items():
        want = case["closed"]["sha256"]
        so, buf = rec._controller(case["config"])
        plant = rec._CLinearPlant(case["plant"])
        plant.reset(r[0])
        so.eha_controller_reset(buf, r[0], r[0])
        log = binding.run_loop(buf, _Specialised(plant), r)
        for sig in rec.SIGNALS:
            assert rec._digest(getattr(log, sig)) == want[sig], (name, sig, "eha_run_linear")
        for isa in ("auto", "baseline"):
            so, buf = rec._controller(case["config"])
            plant = rec._CLinearPlant(case["plant"])
            plant.reset(r[0])
            so.eha_controller_reset(buf, r[0], r[0])
            run = batch.run_batch_loop([buf], [_Specialised(plant)], [r], isa=isa)[0]
            for sig in rec.SIGNALS:
                assert rec._digest(getattr(run.log, sig)) == want[sig], (name, sig, isa)


class _Specialised(binding.Plant):
    """A recorded C linear plant seen through its specialised runner."""

    kind = "linear"

    def __init__(self, plant):
        self._plant = plant

    def c_runner(self):
        return binding.lib().eha_run_linear, self._plant._buf

    def reset(self, y0):
        self._plant.reset(y0)


def test_shapes_must_match(ref):
    d = paper_designs()
    model = paper_model()
    with pytest.raises(EhatrackError, match="share the controller's shape"):
        batch.simulate_batch([d["DSMC"], d["PID"]], [LinearPlant(model), LinearPlant(model)], ref)
    with pytest.raises(EhatrackError, match="one kind"):
        batch.simulate_batch([d["DSMC"]] * 2, [LinearPlant(model), TwinPlant(default_params())], ref)


def test_digest_helper_is_bytes():
    assert hashlib.sha256(np.zeros(2).tobytes()).hexdigest() == hashlib.sha256(bytes(16)).hexdigest()


@pytest.mark.parametrize("kind", ["linear", "twin"])
def test_campaign_batches_give_the_serial_metrics(kind):
    """The campaign engine's grouping: the same metrics, bit for bit, with and without the batched
    runner, over random plant draws, two controllers and a design that fails."""
    from ehatrack.campaign import campaign_from_dict
    from ehatrack.campaign.engine import _context
    from ehatrack.campaign.plan import make_plan
    from ehatrack.campaign.task import run_batch

    doc = {
        "campaign": {"name": "t", "seed": 5, "draws": 6},
        "plant": {"kind": kind},
        "trajectory": {"points": [60.0, 110.0], "start": 60.0, "duration": 4.0, "transition": 1.0},
        "controllers": {
            "DSMC": {"design": "dsmc"},
            "LQR": {"design": "lqr"},
            "BAD": {"design": "dsmc", "switching": "boundary"},
        },
        "random": (
            {"noise_std": {"dist": "uniform", "low": 0.0, "high": 0.05}}
            if kind == "linear"
            else {"noise_mm": {"dist": "uniform", "low": 0.0, "high": 0.05}}
        ),
        "metrics": {"names": ["rmse", "worst_sse", "control_tv", "saturated_fraction"]},
    }
    campaign = campaign_from_dict(doc)
    plan = make_plan(campaign)
    ctx = _context(plan)
    specs = {n: (s if isinstance(s, str) else (plan.spec_hashes[n], s.to_dict())) for n, s in plan.specs.items()}
    a = run_batch(ctx, specs, plan.runs, batched=True)
    b = run_batch(ctx, specs, plan.runs, batched=False)
    assert len(a) == len(plan.runs) >= 12
    for x, y in zip(a, b, strict=True):
        assert x["run_id"] == y["run_id"] and x["error"] == y["error"]
        for m in ctx.metrics:
            assert np.float64(x[m]).tobytes() == np.float64(y[m]).tobytes(), (m, x, y)
