"""python-control in and out: a spec as python-control systems, results as pandas, FRDs.

The controller as a python-control ``nlsys`` (switching, limits and safety kept), simulated
with ``control.input_output_response`` on the plant, follows the C runner sample for sample;
the linear closed loop as ``control.StateSpace`` does where the loop is linear, and its transfer
function is ehatrack's own ``T(z) F(z)`` (the 2-DOF structure: the observer's error is not
excited from rest on the nominal plant); the feedforward as ``control.TransferFunction`` gives
the runner's ``v``.
"""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest

from ehatrack.design import DesignParams, design, paper_designs
from ehatrack.errors import EhatrackError
from ehatrack.ident import welch
from ehatrack.ident.data import from_arrays
from ehatrack.ident.freqresp import model_response
from ehatrack.model.discrete import as_model
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.runtime.simulate import simulate
from ehatrack.spec.controller_spec import Limits
from ehatrack.spec.files import load_spec, save_spec
from ehatrack.spec.iosys import closed_loop_iosys, closed_loop_ss, feedforward_tf, initial_state

N = 3000  # 15 s: three set points of a reference that starts away from zero


def _reference(ts=0.005):
    t = np.arange(N) * ts
    return 20.0 + 15.0 * np.tanh(t - 3.0) - 10.0 * np.tanh(2.0 * (t - 9.0))


def _ahead(spec, ref):
    p = int(spec.preview)
    return np.concatenate([ref[p:], np.full(p, ref[-1])])


def _pc_run(spec, ref, model=None):
    """The loop simulated by python-control, from the state the runtime's reset gives."""
    model = model or spec.model
    loop = closed_loop_iosys(spec, model)
    x_eq, _ = model.equilibrium()
    x0 = np.concatenate([x_eq * ref[0], initial_state(spec, ref[0], ref[0])])
    t = np.arange(ref.size) * spec.ts
    return control.input_output_response(loop, t, _ahead(spec, ref), X0=x0).outputs


SPECS = {
    **paper_designs(),
    "DSMC boundary": design(controller="dsmc", switching="boundary", boundary=1.0),
    "DSMC power": design(controller="dsmc", switching="power", exponent=0.5),
    "DSMC+DOB": design(controller="dsmc", disturbance_noise=1e-3),
    "LQR limited": design(controller="lqr", limits=Limits(u_min=-0.3, u_max=0.3, du_max=0.004)),
    "PID ZN": design(controller="pid", pid="classic"),
}


@pytest.mark.parametrize("name", list(SPECS))
def test_the_nlsys_controller_replays_the_c_runner_bit_for_bit(name):
    """Fed the runner's measurements, the nlsys gives the runner's commands to the last bit."""
    spec = SPECS[name]
    ref = _reference(spec.ts)
    res = simulate(spec, LinearPlant(spec.model), ref)
    t = np.arange(N) * spec.ts
    ctrl = spec.to_iosys()
    x0 = initial_state(spec, ref[0], ref[0])
    out = control.input_output_response(ctrl, t, np.vstack([res.y, _ahead(spec, ref)]), X0=x0).outputs
    assert np.array_equal(out[0], res.u) and np.array_equal(out[1], res.v) and np.array_equal(out[2], res.s)
    assert np.array_equal(out[3], res.r)
    if name == "LQR limited":  # both limits reached
        assert np.max(np.abs(np.diff(res.u))) == pytest.approx(0.004) and np.max(np.abs(res.u)) == 0.3


@pytest.mark.parametrize("name", list(SPECS))
def test_the_nlsys_loop_follows_the_c_runner(name):
    """The loop in python-control (its own plant simulation) against the runner on the same plant.

    With sign switching the loop is chaotic at round-off level (the sliding variable starts at
    about 1e-16 on the nominal plant, DESIGN.md 5): the plant's rounding in python-control flips
    a sign within a few samples, after which the two runs differ by the switching ripple, while
    the tracking (RMSE) stays the same.  Every other law follows to round-off.
    """
    spec = SPECS[name]
    ref = _reference(spec.ts)
    res = simulate(spec, LinearPlant(spec.model), ref)
    out = _pc_run(spec, ref)
    if spec.switching == "sign":
        rmse = [float(np.sqrt(np.mean((ref - y) ** 2))) for y in (res.y, out[0])]
        assert rmse[1] == pytest.approx(rmse[0], rel=1e-3) and np.max(np.abs(out[0] - res.y)) < 0.5
        return
    assert np.max(np.abs(out[0] - res.y)) < 1e-9 and np.max(np.abs(out[1] - res.u)) < 1e-9
    assert np.max(np.abs(out[2] - res.v)) < 1e-9 and np.max(np.abs(out[3] - res.s)) < 1e-6


def test_the_nlsys_of_a_spec_file_and_its_stroke_guard(tmp_path):
    spec = dataclasses.replace(paper_designs()["LQR"], limits=Limits(y_min=-5.0, y_max=30.0, u_fault=0.0))
    spec = load_spec(save_spec(spec, tmp_path / "lqr.toml"))
    ref = _reference(spec.ts)  # goes to 35 mm: past the guard, the runtime latches u_fault
    res = simulate(spec, LinearPlant(spec.model), ref)
    out = _pc_run(spec, ref)
    assert np.any(res.y > 30.0) and np.all(res.u[np.argmax(res.y > 30.0) :] == 0.0)
    assert np.max(np.abs(out[0] - res.y)) < 1e-9 and np.max(np.abs(out[1] - res.u)) < 1e-9
    assert spec.to_iosys().nstates == closed_loop_iosys(spec).nstates - spec.model.order


@pytest.mark.parametrize("name", ["DSMC", "LQR", "DSMC+DOB", "PID"])
def test_the_linear_loop_as_a_state_space(name):
    spec = SPECS[name]
    if spec.kind == "state":
        spec = dataclasses.replace(spec, k_sw=0.0, switching="none")
    ref = _reference(spec.ts)
    res = simulate(spec, LinearPlant(spec.model), ref)
    loop = closed_loop_ss(spec)
    assert isinstance(loop, control.StateSpace) and loop.output_labels == ["y", "u"]
    # about the rest point at ref[0]: (y - r0, u - u_eq r0) answer r - r0
    _, u_eq = spec.model.equilibrium()
    t = np.arange(N) * spec.ts
    fr = control.forced_response(loop, t, _ahead(spec, ref) - ref[0])
    assert np.max(np.abs(fr.outputs[0] + ref[0] - res.y)) < 1e-9
    assert np.max(np.abs(fr.outputs[1] + u_eq * ref[0] - res.u)) < 1e-9
    dc = control.dcgain(loop)  # the 2-DOF loop holds any set point, with the model's rest command
    assert dc[0, 0] == pytest.approx(1.0, abs=1e-9) and dc[1, 0] == pytest.approx(u_eq, abs=1e-9)


def test_the_loop_is_t_times_the_feedforward():
    """r(k + P) -> y is T(z) F(z) with T = Psi (zI - Phi_cl)^-1 Gamma (eq. 20): ehatrack's own loop."""
    spec = dataclasses.replace(paper_designs()["DSMC"], k_sw=0.0, switching="none")
    phi, gamma, psi = spec.model.canonical()
    t_cl = control.ss(phi - np.outer(gamma, spec.k), gamma[:, None], psi[None, :], 0.0, spec.ts)
    ff = feedforward_tf(spec)
    loop = closed_loop_ss(spec)
    w = np.logspace(-1, np.log10(np.pi / spec.ts) - 0.01, 40)
    ours = loop(np.exp(1j * w * spec.ts))[0, 0]
    assert np.max(np.abs(ours - t_cl(np.exp(1j * w * spec.ts)) * ff(np.exp(1j * w * spec.ts)))) < 1e-9
    # ZPETC: zero phase from r(k) to y at every frequency (the preview z^P put back)
    z = np.exp(1j * w * spec.ts)
    assert np.max(np.abs(np.angle(ours * z ** int(spec.preview)))) < 1e-9


def test_the_feedforward_tf_gives_the_runners_v():
    spec = paper_designs()["LQR"]
    ff = feedforward_tf(spec)
    assert ff.ninputs == ff.noutputs == 1 and ff.dt == spec.ts
    ref = _reference(spec.ts)
    res = simulate(spec, LinearPlant(spec.model), ref)
    t = np.arange(N) * spec.ts
    dc = spec.ff_b.sum() / spec.ff_a.sum()
    v = control.forced_response(ff, t, _ahead(spec, ref) - ref[0]).outputs + dc * ref[0]
    assert np.max(np.abs(v - res.v)) < 1e-9
    assert control.dcgain(ff) == pytest.approx(dc)


def test_a_welch_estimate_as_control_frd():
    model = as_model(control.tf([0.02, 0.015], [1.0, -1.5, 0.56], 0.005))  # stable, so open loop
    rng = np.random.default_rng(3)
    u = rng.standard_normal(20_000)
    y = control.forced_response(control.tf(model.tf()), np.arange(u.size) * model.ts, u).outputs
    frf = welch(from_arrays(u, y, ts=model.ts))
    frd = frf.to_frd(model.ts)
    assert isinstance(frd, control.FrequencyResponseData) and frd.dt == model.ts
    omega = 2 * np.pi * frf.freq_hz
    assert np.allclose(frd.frdata[0, 0], frf.response) and np.allclose(frd.omega, omega)
    # the estimate against the model's own response (python-control and ehatrack's)
    band = (frf.freq_hz > 0.5) & (frf.freq_hz < 20.0)
    g = model_response(model, frf.freq_hz[band])
    assert np.allclose(control.frd(model.tf(), omega[band]).frdata[0, 0], g)
    assert np.median(np.abs(frf.response[band] / g - 1.0)) < 0.05


def test_simulation_result_to_pandas():
    spec = paper_designs()["DSMC"]
    res = simulate(spec, LinearPlant(spec.model), _reference(spec.ts))
    df = res.to_pandas()
    assert list(df.columns) == ["r", "y", "y_true", "u", "u_raw", "v", "s", "error"]
    assert df.index.name == "time" and np.array_equal(df.index.to_numpy(), res.time)
    assert np.array_equal(df["u"].to_numpy(), res.u) and df.attrs["name"] == "DSMC"


def test_design_takes_keyword_arguments():
    g = control.tf([-0.03093, 0.3836, -0.2738], [1, -1.887, 1.056, -0.1695], 0.005)
    a = design(g, "lqr", lqr_r=10.0, name="LQR R=10")
    b = design(g, "lqr", DesignParams(lqr_r=10.0), "LQR R=10")
    assert a.k.tolist() == b.k.tolist() and a.name == "LQR R=10"
    c = design(g, "dsmc", DesignParams(dsmc_rho=100.0), switching="boundary", boundary=1.0)
    assert c.switching == "boundary" and c.k_sw == design(g, "dsmc", dsmc_rho=100.0).k_sw
    with pytest.raises(EhatrackError, match="unknown design parameter 'lqr_rr' \\(did you mean 'lqr_r'\\?\\)"):
        design(g, "lqr", lqr_rr=10.0)
    with pytest.raises(EhatrackError, match="lqr_r"):
        design(g, "lqr", lqr_r=-1.0)
