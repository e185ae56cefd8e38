"""The controller chain on an emulated Cortex-M4F (QEMU mps2-an386) against the host.

The paper's 40,000-sample trajectory runs through DSMC-2DOF, LQR-2DOF and PID in closed loop
with eq. (10) as the linear plant (dead band 0.1 V, sensor noise 0.05 mm, seed 1), on the target
and on the host:

* the double build on the target (binary64 in software routines, correctly rounded) equals the
  host's own ``simulate`` (the Python package's C library) in every sample of ``u`` and ``y``;
* the float build (``EHA_REAL_FLOAT``: the chain in binary32 on the FPU) equals the same bench
  built for the host in float, bit for bit, and stays within a stated bound of the double run;
* a DSMC-2DOF step in float takes under 2,000 instructions and its code under 8 KiB.

The target builds compile the step for the specs' state order alone (``EHA_FIXED_ORDER``, as
the firmware export does); the host's library dispatches on the order at run time, so the
double comparison also holds the two paths to each other.

Skipped, with the reason, where the cross toolchain or QEMU is not installed (``make test``
installs them as root on Debian).
"""

from __future__ import annotations

import numpy as np
import pytest

from ehatrack.deploy import cortex_m
from ehatrack.design.api import paper_designs
from ehatrack.experiment.trajectory import paper_trajectory
from ehatrack.model.discrete import paper_model
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.runtime.simulate import simulate

TOOLS, WHY = cortex_m.find_tools()
needs_toolchain = pytest.mark.skipif(TOOLS is None, reason=WHY)
needs_qemu = pytest.mark.skipif(
    TOOLS is None or TOOLS.qemu is None,
    reason=WHY or f"qemu-system-arm with the {cortex_m.QEMU_MACHINE} board is not installed",
)
pytestmark = [needs_toolchain, needs_qemu, pytest.mark.slow]

#: Float32 against the double run, on this trajectory: the largest differences measured were
#: 3.2e-4 V and 2.7e-4 mm (DSMC and LQR; PID 3e-5); binary32 carries 24 bits, so an observer
#: state of ~1e3 mm-units rounds by ~6e-5 per operation.  The bound leaves a factor of 3.
FLOAT_BOUND_U_V = 1e-3
FLOAT_BOUND_Y_MM = 1e-3
#: The state order of the paper's DSMC and LQR (the PID has none).
ORDER = 3


def _plant() -> LinearPlant:
    return LinearPlant(paper_model(), deadband=0.1, noise_std=0.05, seed=1)


@pytest.fixture(scope="module")
def specs():
    return paper_designs()


@pytest.fixture(scope="module")
def ref():
    return paper_trajectory().r


@pytest.fixture(scope="module")
def host_runs(specs, ref):
    return {name: simulate(spec, _plant(), ref) for name, spec in specs.items()}


@pytest.fixture(scope="module")
def target_double(specs, ref, tmp_path_factory):
    build = cortex_m.build_bench(
        specs, _plant(), tmp_path_factory.mktemp("m4-double"), real="double", fixed_order=ORDER, tools=TOOLS
    )
    return build, cortex_m.run_bench(build, ref, tools=TOOLS)


@pytest.fixture(scope="module")
def target_float(specs, ref, tmp_path_factory):
    build = cortex_m.build_bench(
        specs, _plant(), tmp_path_factory.mktemp("m4-float"), real="float", fixed_order=ORDER, tools=TOOLS
    )
    return build, cortex_m.run_bench(build, ref, tools=TOOLS)


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype="<f8").view("<u8")


def test_paper_trajectory_has_40000_samples(ref):
    assert ref.size == 40000


def test_the_fixed_order_is_the_specs(specs):
    assert {n for n in (s.config_numbers()["n"] for s in specs.values()) if n} == {ORDER}


@pytest.mark.parametrize("name", ["DSMC", "LQR", "PID"])
def test_double_on_target_is_the_host_run_bit_for_bit(name, target_double, host_runs):
    _, run = target_double
    host = host_runs[name]
    assert np.array_equal(_bits(run.u[name]), _bits(host.u)), "u differs"
    assert np.array_equal(_bits(run.y[name]), _bits(host.y)), "measured y differs"
    assert np.array_equal(_bits(run.y_true[name]), _bits(host.y_true)), "true y differs"
    assert f"{name} samples=40000 replay_mismatches=0" in " ".join(run.lines)


@pytest.mark.parametrize("name", ["DSMC", "LQR", "PID"])
def test_float_on_target_is_the_host_float_build_bit_for_bit(name, specs, ref, target_float, tmp_path_factory):
    host_build = _host_float_build(specs, tmp_path_factory)
    host = cortex_m.run_bench(host_build, ref, tools=TOOLS)
    _, run = target_float
    assert np.array_equal(_bits(run.u[name]), _bits(host.u[name])), "u differs"
    assert np.array_equal(_bits(run.y[name]), _bits(host.y[name])), "y differs"


_HOST_FLOAT: dict = {}


def _host_float_build(specs, tmp_path_factory):
    if "build" not in _HOST_FLOAT:
        if TOOLS.host_cc is None:
            pytest.skip("no host C compiler for the host float build")
        _HOST_FLOAT["build"] = cortex_m.build_bench(
            specs, _plant(), tmp_path_factory.mktemp("host-float"), real="float", target="host", tools=TOOLS
        )
    return _HOST_FLOAT["build"]


@pytest.mark.parametrize("name", ["DSMC", "LQR", "PID"])
def test_float_stays_within_the_stated_bound_of_double(name, target_float, host_runs):
    _, run = target_float
    host = host_runs[name]
    assert np.max(np.abs(run.u[name] - host.u)) <= FLOAT_BOUND_U_V
    assert np.max(np.abs(run.y_true[name] - host.y_true)) <= FLOAT_BOUND_Y_MM
    # and the float32 arithmetic is really there: not a double run in disguise
    assert not np.array_equal(run.u[name], host.u)


def test_dsmc_step_in_float_is_under_2000_instructions(target_float):
    _, run = target_float
    counts = run.instructions["DSMC"]
    assert counts.size == 40000
    assert 50 < counts.min() <= counts.max() < 2000
    # PID is the smallest law, DSMC the largest
    assert run.instructions["PID"].max() < run.instructions["LQR"].min() <= counts.max()


def test_double_step_counts_show_the_software_floating_point(target_double, target_float):
    _, d = target_double
    _, f = target_float
    # binary64 without an FPU: each operation is a library call of tens of instructions
    assert np.median(d.instructions["DSMC"]) > 5 * np.median(f.instructions["DSMC"])


def test_dsmc_step_code_is_under_8_kib(target_float):
    build, _ = target_float
    sizes = cortex_m.symbol_sizes(build)
    assert 0 < sizes["eha_controller_step"] < 8192
    chain = cortex_m.linked_sizes(build)
    assert chain["src/control/controller.c"]["text"] >= sizes["eha_controller_step"]
    assert all(v["data"] == 0 and v["bss"] == 0 for k, v in chain.items() if k.startswith("src/control/"))


def test_stack_of_a_step_is_measured_and_small(target_float):
    build, run = target_float
    for name in ("DSMC", "LQR", "PID"):
        assert 0 < run.step_stack_bytes[name] < 512
    # the frame the compiler reserves bounds the depth the painted stack saw being written
    su = cortex_m.stack_usage(build)
    assert run.step_stack_bytes["DSMC"] <= su["eha_controller_step"]
