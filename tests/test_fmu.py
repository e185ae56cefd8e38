"""The twin and a controller as FMI 2.0 co-simulation FMUs, checked with FMPy.

* ``fmpy.validate`` finds no problem in either FMU (schema and FMI rules);
* FMPy simulating the twin FMU under the command log of the paper's DSMC on the C twin
  reproduces the twin's position to 1e-9 mm;
* the two FMUs connected in an FMPy master (controller stepped before the plant) reproduce
  ``simulate`` of the same spec on the C twin;
* bad parameter values set through FMI are refused with fmi2Error and a logged message.
"""

from __future__ import annotations

import ctypes
import zipfile

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy", reason="fmpy (a test dependency: pip install -e '.[test]') is not installed")
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.model_description import read_model_description  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from ehatrack.deploy.fmu import build_controller_fmu, build_twin_fmu  # noqa: E402
from ehatrack.design.api import paper_designs  # noqa: E402
from ehatrack.experiment.trajectory import paper_trajectory  # noqa: E402
from ehatrack.runtime.simulate import simulate  # noqa: E402
from ehatrack.twin import TwinPlant, default_params  # noqa: E402

#: Samples of the paper trajectory the quick checks run (4 s); the slow ones run all 40,000.
QUICK = 800


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("fmu")
    spec = paper_designs()["DSMC"]
    return build_twin_fmu(d / "twin.fmu"), build_controller_fmu(spec, d / "dsmc.fmu"), spec


def test_both_fmus_validate(fmus):
    twin, ctrl, _ = fmus
    assert validate_fmu(str(twin)) == []
    assert validate_fmu(str(ctrl)) == []


def test_model_descriptions_name_units_and_carry_sources(fmus):
    twin, ctrl, spec = fmus
    md = read_model_description(str(twin))
    by = {v.name: v for v in md.modelVariables}
    assert by["u"].causality == "input" and by["u"].unit == "V"
    assert by["y"].causality == "output" and by["y"].unit == "mm"
    assert by["supply_bar"].causality == "parameter" and by["supply_bar"].unit == "bar"
    assert float(by["supply_bar"].start) == default_params().supply_bar
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    mc = read_model_description(str(ctrl))
    cb = {v.name: v for v in mc.modelVariables}
    assert cb["u"].unit == "V" and cb["r_preview"].unit == "mm"
    assert float(cb["Ts"].start) == spec.ts and int(cb["preview"].start) == spec.preview
    assert mc.defaultExperiment.stepSize == str(spec.ts) or float(mc.defaultExperiment.stepSize) == spec.ts
    for path in (twin, ctrl):
        names = zipfile.ZipFile(path).namelist()
        assert any(n.startswith("binaries/linux64/") and n.endswith(".so") for n in names)
        assert "sources/fmu_glue.c" in names and "sources/eha/common.h" in names


def _twin_reference(spec, n):
    ref = paper_trajectory().r[:n]
    return ref, simulate(spec, TwinPlant(), ref)


def _check_twin_under_command_log(twin_fmu, spec, n):
    ref, run = _twin_reference(spec, n)
    ts = spec.ts
    signal = np.zeros(n, dtype=[("time", np.float64), ("u", np.float64)])
    signal["time"] = np.arange(n) * ts
    signal["u"] = run.u
    result = fmpy.simulate_fmu(
        str(twin_fmu),
        start_time=0.0,
        stop_time=(n - 1) * ts,
        step_size=ts,
        output_interval=ts,
        input=signal,
        output=["position", "y"],
        start_values={"y_start": float(ref[0])},
    )
    assert result.size == n
    assert np.max(np.abs(result["position"] - run.y_true)) <= 1e-9
    return result, run


def test_twin_fmu_reproduces_the_c_twin_under_a_command_log(fmus):
    twin, _, spec = fmus
    _check_twin_under_command_log(twin, spec, QUICK)


@pytest.mark.slow
def test_twin_fmu_reproduces_the_c_twin_over_the_paper_trajectory(fmus):
    twin, _, spec = fmus
    result, run = _check_twin_under_command_log(twin, spec, 40000)
    # the sensor draws the same noise in the same order: the measured position too
    assert np.max(np.abs(result["y"] - run.y)) <= 1e-9


def _slave(path, logs=None):
    md = read_model_description(str(path))
    unzipdir = fmpy.extract(str(path))
    cb = None
    if logs is not None:

        def cb(component, instance_name, status, category, message):
            logs.append((status, message.decode()))

    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzipdir,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="test",
        fmiCallLogger=None,
    )
    slave.instantiate(callbacks=_callbacks(cb) if cb else None)
    return slave, {v.name: v.valueReference for v in md.modelVariables}


def _callbacks(log):
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(log)
    callbacks.allocateMemory = fmpy.fmi2.fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    callbacks.freeMemory = fmpy.fmi2.fmi2CallbackFreeMemoryTYPE(fmpy.free)
    _KEEP.append(callbacks)
    return callbacks


_KEEP: list = []


def _closed_loop(fmus, n):
    twin_path, ctrl_path, spec = fmus
    ref, run = _twin_reference(spec, n)
    twin, tv = _slave(twin_path)
    ctrl, cv = _slave(ctrl_path)
    for s in (twin, ctrl):
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    y0 = float(ref[0])
    twin.setReal([tv["y_start"]], [y0])
    ctrl.setReal([cv["y_start"], cv["r_start"]], [y0, y0])
    for s in (twin, ctrl):
        s.exitInitializationMode()
    p = spec.preview
    u = np.empty(n)
    y = np.empty(n)
    ts = spec.ts
    for k in range(n):
        yk = twin.getReal([tv["y"]])[0]
        ctrl.setReal([cv["y"], cv["r_preview"]], [yk, float(ref[min(k + p, n - 1)])])
        ctrl.doStep(k * ts, ts)
        uk = ctrl.getReal([cv["u"]])[0]
        twin.setReal([tv["u"]], [uk])
        twin.doStep(k * ts, ts)
        u[k], y[k] = uk, yk
    for s in (twin, ctrl):
        s.terminate()
        s.freeInstance()
    return u, y, run


def _bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def test_two_fmus_connected_reproduce_simulate(fmus):
    u, y, run = _closed_loop(fmus, QUICK)
    assert np.array_equal(_bits(u), _bits(run.u))
    assert np.array_equal(_bits(y), _bits(run.y))


@pytest.mark.slow
def test_two_fmus_connected_reproduce_simulate_over_the_paper_trajectory(fmus):
    u, y, run = _closed_loop(fmus, 40000)
    assert np.array_equal(_bits(u), _bits(run.u))
    assert np.array_equal(_bits(y), _bits(run.y))


@pytest.mark.parametrize(
    ("name", "value", "words"),
    [
        ("supply_bar", 5000.0, "supply_bar = 5000 bar is outside its range"),
        ("mass_kg", float("nan"), "mass_kg = nan"),
        ("position", 1.0, "position is an output"),
    ],
)
def test_twin_refuses_a_bad_value_set_through_fmi(fmus, name, value, words):
    logs: list = []
    slave, vr = _slave(fmus[0], logs)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    with pytest.raises(FMICallException) as err:
        slave.setReal([vr[name]], [value])
    assert err.value.status == 3  # fmi2Error
    assert any(status == 3 and words in msg for status, msg in logs), logs
    # the instance is still usable: good values go through and it initialises
    slave.setReal([vr["supply_bar"]], [90.0])
    slave.exitInitializationMode()
    slave.doStep(0.0, 0.005)
    slave.freeInstance()


def test_twin_refuses_an_inconsistent_combination_at_initialisation(fmus):
    logs: list = []
    slave, vr = _slave(fmus[0], logs)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([vr["rod_mm"]], [80.0])  # within its own range, but wider than the 63 mm bore
    with pytest.raises(FMICallException):
        slave.exitInitializationMode()
    assert any("rod_mm must be smaller than bore_mm" in msg for _, msg in logs), logs
    slave.setReal([vr["rod_mm"]], [30.0])
    slave.exitInitializationMode()
    with pytest.raises(FMICallException):
        slave.doStep(0.0, 0.0031)  # not a whole number of samples
    assert any("multiple" in msg for _, msg in logs)
    with pytest.raises(FMICallException):
        slave.setReal([vr["supply_bar"]], [90.0])  # a fixed parameter after initialisation
    slave.freeInstance()


def test_controller_refuses_bad_limits(fmus):
    logs: list = []
    slave, vr = _slave(fmus[1], logs)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([vr["u_min"], vr["u_max"]], [5.0, -5.0])
    with pytest.raises(FMICallException):
        slave.exitInitializationMode()
    assert any("u_min must be below u_max" in msg for _, msg in logs), logs
    with pytest.raises(FMICallException):
        slave.setReal([vr["Ts"]], [0.001])
    assert any("Ts is an constant" in msg or "Ts is a constant" in msg for _, msg in logs), logs
    slave.setReal([vr["u_min"], vr["u_max"]], [-10.0, 10.0])
    slave.exitInitializationMode()
    with pytest.raises(FMICallException):
        slave.doStep(0.0, 0.01)  # two samples at once
    slave.freeInstance()


def test_cli_writes_both(tmp_path, fmus):
    from ehatrack.cli import main
    from ehatrack.spec.files import save_spec

    spec_file = tmp_path / "pid.toml"
    save_spec(paper_designs()["PID"], spec_file)
    assert main(["fmu", str(spec_file), "-o", str(tmp_path / "pid.fmu")]) == 0
    assert main(["fmu", "twin", "-o", str(tmp_path / "twin.fmu")]) == 0
    assert validate_fmu(str(tmp_path / "pid.fmu")) == []
    assert main(["fmu", "twin", "-o", str(tmp_path / "twin.zip")]) == 2
    assert ctypes.sizeof(ctypes.c_double) == 8
