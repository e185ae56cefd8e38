"""The reference-scheduled loop and the valve's inverse learned on line: each where it must help,
their spec tables and design, and the rules that refuse what cannot run."""

from dataclasses import replace

import numpy as np
import pytest

from ehatrack.design.api import DesignParams, design
from ehatrack.errors import EhatrackError
from ehatrack.experiment.plant_config import PlantConfig, build_plant
from ehatrack.experiment.trajectory import paper_trajectory, point_to_point
from ehatrack.model.discrete import DiscreteModel
from ehatrack.runtime.controller import Controller
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.runtime.simulate import simulate, simulate_learning
from ehatrack.spec.cheader import spec_to_c_header
from ehatrack.spec.controller_spec import ControllerSpec, Schedule, Valve

# eq. (10) with its pole 1.0018 at exactly 1 (examples/campaign_bench.toml's design model)
MODEL = DiscreteModel(
    [0.0, -0.03093, 0.3836, -0.2738], [1.0, -1.8852392063754826, 1.0544412764492412, -0.16920207007375865], 0.005
)
MOVE = dict(sensor_noise=0.03, input_noise=0.01, disturbance_noise=0.002, lqr_r=100.0)
HOLD = dict(hold_input_noise=0.0002, hold_disturbance_noise=0.00002, hold_lqr_r=3000.0)
TRAJ = paper_trajectory()


def _holds(traj, after_s: float = 1.0) -> np.ndarray:
    """Samples of the holds, from ``after_s`` after each move."""
    moving = np.abs(np.diff(traj.r, prepend=traj.r[0])) > 1e-12
    recent = np.convolve(moving.astype(float), np.ones(int(after_s / traj.ts)), mode="full")[: traj.r.size] > 0
    return ~recent


def _twin(seed=1, **overrides):
    return build_plant(PlantConfig(kind="twin", overrides=overrides, seed=seed))


def _metrics(res, mask=None):
    e = res.r - res.y_true
    e = e if mask is None else e[mask]
    return float(np.sqrt(np.mean(e**2))), float(np.max(np.abs(e))), float(np.sum(np.abs(np.diff(res.u))))


def test_schedule_averages_the_sensor_noise_in_the_holds():
    """On the twin with 0.03 mm of sensor noise the hold design cuts the true jitter and the TV.

    Without overlap: with one, the slow hold loop has to cross the dead band after each move by
    itself, which is the valve inverse's job (the next tests).
    """
    plain = design(MODEL, "lqr", DesignParams(**MOVE))
    sched = design(MODEL, "lqr", DesignParams(**MOVE, **HOLD))
    assert sched.schedule.active and not plain.schedule.active
    holds = _holds(TRAJ)
    r0, _, tv0 = _metrics(simulate(plain, _twin(noise_mm=0.03, overlap=0.0), TRAJ.r), holds)
    r1, _, tv1 = _metrics(simulate(sched, _twin(noise_mm=0.03, overlap=0.0), TRAJ.r), holds)
    assert r1 < 0.6 * r0, (r0, r1)
    assert tv1 < 0.5 * tv0, (tv0, tv1)


def test_schedule_with_the_move_design_in_the_holds_is_the_plain_loop():
    plain = design(MODEL, "lqr", DesignParams(**MOVE))
    same = replace(plain, schedule=Schedule(tuple(plain.observer_gain), tuple(plain.k)))
    a = simulate(plain, LinearPlant(MODEL, noise_std=0.02, seed=3), TRAJ.r[:8000])
    b = simulate(same, LinearPlant(MODEL, noise_std=0.02, seed=3), TRAJ.r[:8000])
    np.testing.assert_allclose(b.u, a.u, atol=1e-9)


def test_the_valve_inverse_learns_the_overlap_of_the_bench_and_cuts_the_move_errors():
    """Twin with a 0.25 V overlap, guessed at 0.1 V: the edge is learned, the error drops by half."""
    spec = design(MODEL, "lqr", DesignParams(**MOVE, **HOLD, valve_inverse=True, valve_edge=0.1, valve_trials=2))
    assert spec.learning_trials == 2 and spec.preview == 2 + spec.valve.ramp
    without = design(MODEL, "lqr", DesignParams(**MOVE, **HOLD))
    bench = dict(overlap=0.025, force_n=60.0, noise_mm=0.0, quantisation_mm=0.0)
    runs = simulate_learning(spec, lambda j: _twin(seed=j, **bench), TRAJ.r)
    _, max_without, _ = _metrics(simulate(without, _twin(**bench), TRAJ.r))
    rms = [_metrics(r)[0] for r in runs]
    worst = [_metrics(r)[1] for r in runs]
    assert worst[-1] < 0.5 * worst[0] and worst[-1] < 0.5 * max_without, (worst, max_without)
    assert rms[-1] < 0.5 * rms[0], rms
    # what it learned, read from the C instance after as many trials
    ctl = Controller(spec)
    for j in range(3):
        simulate(spec, _twin(seed=j, **bench), TRAJ.r, controller=ctl)
    state = ctl.valve_state
    assert 0.25 - 0.05 <= state["edge"] <= 0.25, state  # biased low by its margin, never past the edge
    assert state["side"] in (-1, 1)
    # forget: back to the guess, and the next trial is the first one again
    ctl.forget()
    assert ctl.valve_state["edge"] == pytest.approx(0.1)
    again = simulate(spec, _twin(seed=0, **bench), TRAJ.r, controller=ctl)
    np.testing.assert_array_equal(again.u, runs[0].u)


def test_the_preview_lead_leaves_the_feedforward_unchanged():
    spec = design(MODEL, "lqr", DesignParams(**MOVE, valve_inverse=True, valve_ramp_s=0.05))
    plain = design(MODEL, "lqr", DesignParams(**MOVE))
    lead = spec.valve.ramp
    assert lead == 10
    np.testing.assert_array_equal(spec.ff_b[:lead], 0.0)
    np.testing.assert_array_equal(spec.ff_b[lead:], plain.ff_b)
    moves = point_to_point([20.0, 5.0], start=10.0, duration=8.0, transition=1.0).r
    r = np.concatenate([np.full(50, 10.0), moves])  # at rest over the preview, as a run starts
    a = simulate(plain, LinearPlant(MODEL), r)
    b = simulate(replace(spec, valve=Valve()), LinearPlant(MODEL), r)  # the lead without the valve
    n = r.size - spec.preview  # the runner holds the last sample of the reference at the end
    np.testing.assert_allclose(b.v[:n], a.v[:n], rtol=0, atol=1e-12)


def test_schedule_and_valve_round_trip_through_a_file_and_the_c_header(tmp_path):
    from ehatrack.spec.files import load_spec, save_spec

    spec = design(MODEL, "lqr", DesignParams(**MOVE, **HOLD, valve_inverse=True, valve_trials=3))
    back = load_spec(save_spec(spec, tmp_path / "s.toml"))
    assert back.schedule == spec.schedule and back.valve == spec.valve
    assert back.config_numbers().keys() == spec.config_numbers().keys()
    for k, v in spec.config_numbers().items():
        np.testing.assert_allclose(back.config_numbers()[k], v, rtol=1e-12, err_msg=k)
    n = spec.config_numbers()
    assert n["sched_on"] == 1 and n["valve_on"] == 1 and n["valve_ramp"] == 10
    assert n["sched_settle"] == round(0.3 / 0.005) + 10 and n["sched_ramp"] == 100
    assert n["k_hold"][-1] == 1.0  # the law cancels the disturbance estimate in holds too
    header = spec_to_c_header(spec)
    assert ".sched_on = 1" in header and ".valve_edge = " in header


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(schedule=Schedule((1.0, 2.0), (0.1, 0.2, 0.3))), "schedule.hold_gain has 2 entries"),
        (dict(schedule=Schedule((0.5, 0.3, 0.2, 0.01), (0.1, 0.2))), "schedule.hold_k has 2 entries"),
        (dict(schedule=Schedule((50.0, 0.0, 0.0, 0.0), (0.6, -0.5, 0.08))), "unstable at the blend"),
        (dict(valve=Valve(0.1, ramp=8, active=True)), "valve.ramp = 8 samples needs a feedforward preview"),
    ],
)
def test_specs_that_cannot_run_are_refused(change, message):
    spec = design(MODEL, "lqr", DesignParams(**MOVE))
    with pytest.raises(EhatrackError, match=message):
        replace(spec, **change)


def test_the_scheduled_chain_refuses_switching_pid_and_a_second_compensation():
    dsmc = design(MODEL, "dsmc", DesignParams(**MOVE))
    with pytest.raises(EhatrackError, match="does not switch"):
        design(MODEL, "dsmc", DesignParams(**MOVE, **HOLD))
    with pytest.raises(EhatrackError, match=r"law\.switching = 'none'"):
        replace(dsmc, valve=Valve(0.1, active=True))
    with pytest.raises(EhatrackError, match="keep one"):
        design(MODEL, "lqr", DesignParams(**MOVE, valve_inverse=True, deadband_comp=0.1))
    with pytest.raises(EhatrackError, match="hold_disturbance_noise must be > 0"):
        design(MODEL, "lqr", DesignParams(**MOVE, hold_input_noise=0.001))
    with pytest.raises(EhatrackError, match="at most 16"):
        design(MODEL, "lqr", DesignParams(**MOVE, valve_inverse=True, valve_ramp_s=0.1))
    with pytest.raises(EhatrackError, match=r"exceeds valve\.edge_max"):
        Valve(0.3, 0.2, active=True)
    with pytest.raises(EhatrackError, match="PID"):
        replace(ControllerSpec.pid(1.0, model=MODEL), valve=Valve(0.1, active=True))


def test_the_firmware_export_compiles_the_scheduled_chain_for_a_spec_that_uses_it(tmp_path):
    from ehatrack.deploy.firmware import export_firmware

    plain = design(MODEL, "lqr", DesignParams(**MOVE))
    best = design(MODEL, "lqr", DesignParams(**MOVE, **HOLD, valve_inverse=True))
    export_firmware(plain, tmp_path / "plain")
    export_firmware(best, tmp_path / "best")
    assert "SCHEDULE ?= 0" in (tmp_path / "plain" / "Makefile").read_text()
    assert "SCHEDULE ?= 1" in (tmp_path / "best" / "Makefile").read_text()


def test_the_noise_floor_of_the_hold_and_move_designs():
    from ehatrack.study.noise_floor import loop_noise, schedule_floor, still_estimate_rms

    # the ideal hold: the running mean of white noise, checked by simulation
    rng = np.random.default_rng(0)
    n = rng.normal(0.0, 0.03, size=(400, 4000))
    running = np.cumsum(n, axis=1) / np.arange(1, 4001)
    assert still_estimate_rms(0.03, 20.0) == pytest.approx(float(np.sqrt(np.mean(running**2))), rel=0.03)
    spec = design(MODEL, "lqr", DesignParams(**MOVE, **HOLD))
    f = schedule_floor(spec, 0.03)
    plain = design(MODEL, "lqr", DesignParams(**MOVE))
    assert f["move_noise_rms"] == pytest.approx(0.03 * loop_noise(plain).noise_gain)
    # the hold design averages: several times less noise than the move design, above the ideal
    assert f["ideal_hold_rms"] < f["hold_noise_rms"] < 0.5 * f["move_noise_rms"]
