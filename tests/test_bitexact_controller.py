"""The C controller chain, bit for bit, against outputs recorded from the code as it was before
its step was fused into fixed-order kernels (``tests/data/bitexact_controller.json``).

Each case is one controller configuration: the exact numbers of ``eha_controller_config_t``,
stored as hex floats, so that a change in the design code cannot move this test.  Each is
driven two ways through the C runner ``eha_run``:

- *open loop*: the measured position is a fixed sequence (the reference, late and offset, plus a
  pseudo-random perturbation from an integer generator), handed in by a replay plant;
- *closed loop*: a C linear plant (the case's design model with a valve dead band and a
  quantised sensor, no noise).

The reference is nine smooth moves between the paper's set points, computed with plain float
arithmetic (exactly rounded, so the same on every machine).  Every logged signal must equal the
recording bit for bit (SHA-256 of its float64 bytes); every 200th command is stored too, to show
where a mismatch starts.  The cases cover the paper's DSMC, LQR and PID, the boundary-layer and
power-rate switching, the disturbance-augmented observer (order 4), orders 2 and 5, a ZMETC
feedforward with a rate limit and a stroke guard that trips, and a saturating PID.

Re-record only for an intended change of the arithmetic, and say so in the commit::

    python tests/test_bitexact_controller.py --record
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from ehatrack.runtime import binding

DATA = Path(__file__).parent / "data" / "bitexact_controller.json"
SIGNALS = ("y_meas", "u", "u_raw", "v", "r", "s")
N_SAMPLES = 9 * 900
DECIMATE = 200

_dbl = ctypes.c_double
_getter = ctypes.CFUNCTYPE(_dbl, ctypes.c_void_p)
_stepper = ctypes.CFUNCTYPE(None, ctypes.c_void_p, _dbl)


# --- inputs -------------------------------------------------------------------------------
def reference() -> np.ndarray:
    """Nine moves between the paper's set points: 1 s smoothstep, 3.5 s hold (mm)."""
    points = [0.0, 40.0, 60.0, 80.0, 100.0, 20.0, 90.0, 70.0, 50.0, 10.0]
    r = []
    for seg in range(9):
        a, b = points[seg], points[seg + 1]
        for i in range(900):
            t = i / 200.0 if i < 200 else 1.0
            r.append(a + (b - a) * (t * t * (3.0 - 2.0 * t)))
    return np.array(r)


def measured(ref: np.ndarray) -> np.ndarray:
    """Open-loop position: r three samples late, 0.3 mm low, +-0.05 mm of integer-LCG noise."""
    state = 12345
    y = np.empty(ref.size)
    for k in range(ref.size):
        state = (6364136223846793005 * state + 1442695040888963407) % (1 << 64)
        noise = ((state >> 11) / float(1 << 53) - 0.5) * 0.1
        y[k] = ref[max(k - 3, 0)] - 0.3 + noise
    return y


# --- recorded numbers <-> JSON --------------------------------------------------------------
def _enc(v):
    if isinstance(v, int):
        return v
    if isinstance(v, float):
        return float.hex(v)
    return [float.hex(float(x)) for x in v]


def _dec(v):
    if isinstance(v, int):
        return v
    if isinstance(v, str):
        return float.fromhex(v)
    return np.array([float.fromhex(x) for x in v])


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, dtype="<f8").tobytes()).hexdigest()


# --- drivers --------------------------------------------------------------------------------
class _ReplayPlant(binding.Plant):
    """Hands the runner a fixed measurement sequence (Python callbacks, test only)."""

    def __init__(self, y: np.ndarray):
        self.y = y
        self.k = 0
        self._fns = (
            _getter(lambda _s: float(self.y[min(self.k, self.y.size - 1)])),
            _getter(lambda _s: float(self.y[min(self.k, self.y.size - 1)])),
            _stepper(lambda _s, _u: setattr(self, "k", self.k + 1)),
        )

    def interface(self) -> binding.CPlantInterface:
        ptr = [ctypes.cast(f, ctypes.c_void_p).value for f in self._fns]
        return binding.CPlantInterface(None, *ptr)

    def reset(self, y0: float) -> None:
        self.k = 0


class _CLinearPlant(binding.Plant):
    """The C linear plant from recorded matrices."""

    def __init__(self, plant: dict):
        so = binding.lib()
        self._buf = binding.instance_buffer(so.eha_sizeof_plant_linear())
        n = int(plant["n"])
        code = so.eha_plant_linear_init(
            self._buf,
            n,
            binding.as_c_array(plant["phi"]),
            binding.as_c_array(plant["gamma"]),
            binding.as_c_array(plant["psi"]),
            -10.0,
            10.0,
            plant["deadband"],
            0.0,
            plant["quant"],
            0,
        )
        binding.check_status(code, "linear plant")
        self._x_eq = plant["x_eq"]

    def interface(self) -> binding.CPlantInterface:
        return binding.lib().eha_plant_linear_interface(self._buf)

    def reset(self, y0: float) -> None:
        binding.lib().eha_plant_linear_reset(self._buf, binding.as_c_array(self._x_eq * y0))


def _controller(numbers: dict):
    so = binding.lib()
    cfg = binding.ControllerConfig.from_numbers(numbers)
    buf = binding.instance_buffer(so.eha_sizeof_controller())
    binding.check_status(so.eha_controller_init(buf, ctypes.byref(cfg)), "controller")
    return so, buf


def run_case(case: dict, mode: str, ref: np.ndarray) -> dict[str, np.ndarray]:
    """Logged signals of one case driven open loop (replayed y) or closed loop (C plant)."""
    so, buf = _controller(case["config"])
    if mode == "open":
        y = measured(ref)
        plant: binding.Plant = _ReplayPlant(y)
        y0 = y[0]
    else:
        plant = _CLinearPlant(case["plant"])
        y0 = ref[0]
    plant.reset(y0)
    so.eha_controller_reset(buf, y0, ref[0])
    log = binding.run_loop(buf, plant, ref)
    return {name: getattr(log, name) for name in SIGNALS}


def step_by_step(case: dict, ref: np.ndarray) -> np.ndarray:
    """The open-loop commands through ``eha_controller_step`` one call at a time."""
    so, buf = _controller(case["config"])
    y = measured(ref)
    so.eha_controller_reset(buf, y[0], ref[0])
    preview = int(case["config"]["ff_preview"])
    last = ref.size - 1
    return np.array([so.eha_controller_step(buf, y[k], ref[min(k + preview, last)]) for k in range(ref.size)])


# --- the recording ----------------------------------------------------------------------------
def _cases() -> dict[str, dict]:
    """Controller configurations and plants of the recording (design code, record time only)."""
    import control

    from ehatrack.design.api import DesignParams, design, paper_designs
    from ehatrack.model.discrete import as_model, paper_model
    from ehatrack.spec.controller_spec import Limits

    paper = paper_model()
    m2 = as_model(control.tf([0.0, 0.05, 0.03], [1, -1.6, 0.6], 0.005))
    m5 = as_model(control.tf([0.01, 0.02, 0.015, 0.005, 0.001], np.poly([0.99, 0.8, 0.5, 0.3, 0.1]), 0.005))
    specs = dict(paper_designs())
    specs = {f"paper_{k.lower()}": (v, paper) for k, v in specs.items()}
    specs["dsmc_boundary"] = (design(None, "dsmc", DesignParams(switching="boundary", boundary=1.0)), paper)
    specs["dsmc_power"] = (design(None, "dsmc", DesignParams(switching="power", exponent=0.5)), paper)
    specs["dsmc_disturbance"] = (design(None, "dsmc", DesignParams(disturbance_noise=0.01)), paper)
    specs["dsmc_zmetc_rate_guard"] = (
        design(None, "dsmc", DesignParams(feedforward="zmetc", limits=Limits(du_max=0.3, y_min=-5.0, y_max=95.0))),
        paper,
    )
    specs["pid_saturating"] = (design(None, "pid", DesignParams(limits=Limits(u_min=-2.0, u_max=2.0))), paper)
    specs["lqr_order2"] = (design(m2, "lqr"), m2)
    specs["dsmc_order5"] = (design(m5, "dsmc"), m5)
    cases = {}
    for name, (spec, model) in specs.items():
        phi, gamma, psi = model.canonical()
        x_eq, _ = model.equilibrium()
        plant = {
            "n": model.order,
            "phi": phi.ravel(),
            "gamma": gamma,
            "psi": psi,
            "x_eq": x_eq,
            "deadband": 0.1,
            "quant": 0.005,
        }
        cases[name] = {"config": spec.config_numbers(), "plant": plant}
    return cases


def record() -> None:
    """Write the data file from the present code."""
    ref = reference()
    out = {}
    for name, case in _cases().items():
        entry = {
            "config": {k: _enc(v) for k, v in case["config"].items()},
            "plant": {k: _enc(v) for k, v in case["plant"].items()},
        }
        for mode in ("open", "closed"):
            sig = run_case(case, mode, ref)
            entry[mode] = {
                "sha256": {k: _digest(v) for k, v in sig.items()},
                "u_every_200": [float.hex(float(x)) for x in sig["u"][::DECIMATE]],
            }
        out[name] = entry
        print(f"recorded {name}")
    DATA.parent.mkdir(exist_ok=True)
    DATA.write_text(json.dumps(out, indent=1) + "\n")


# --- the tests --------------------------------------------------------------------------------
def _recorded() -> dict:
    doc = json.loads(DATA.read_text())
    for entry in doc.values():
        entry["config"] = {k: _dec(v) for k, v in entry["config"].items()}
        entry["plant"] = {k: _dec(v) for k, v in entry["plant"].items()}
    return doc


RECORDED = _recorded() if DATA.exists() else {}


def test_recording_covers_the_cases():
    assert len(RECORDED) == 10
    kinds = {e["config"]["kind"] for e in RECORDED.values()}
    orders = {e["config"]["n"] for e in RECORDED.values()}
    modes = {e["config"].get("switch_mode") for e in RECORDED.values()}
    assert kinds == {0, 1} and {2, 3, 4, 5} <= orders and {0, 1, 2, 3} <= modes


@pytest.mark.parametrize("mode", ["open", "closed"])
@pytest.mark.parametrize("name", sorted(RECORDED))
def test_outputs_bit_identical_to_recording(name, mode):
    case = RECORDED[name]
    sig = run_case(case, mode, reference())
    rec = case[mode]
    u_dec = np.array([float.fromhex(x) for x in rec["u_every_200"]])
    bad = [k for k, v in sig.items() if _digest(v) != rec["sha256"][k]]
    if bad:
        diff = np.flatnonzero(sig["u"][::DECIMATE].view(np.uint64) != u_dec.view(np.uint64))
        where = f"first stored u differs at sample {diff[0] * DECIMATE}" if diff.size else "stored u samples agree"
        gap = np.max(np.abs(sig["u"][::DECIMATE] - u_dec))
        pytest.fail(f"{name} ({mode} loop): {', '.join(bad)} differ from the recording; {where}, max |du| {gap:.3g} V")
    # it is a real run: the command moves and, where switching, the surface is used
    assert np.ptp(sig["u"]) > 0.5 and math.isfinite(float(sig["u"].sum()))


@pytest.mark.parametrize("name", sorted(RECORDED))
def test_single_steps_equal_the_runner(name):
    """``eha_controller_step`` called one sample at a time is the runner's command bit for bit."""
    case = RECORDED[name]
    ref = reference()
    u_steps = step_by_step(case, ref)
    u_run = run_case(case, "open", ref)["u"]
    np.testing.assert_array_equal(u_steps.view(np.uint64), u_run.view(np.uint64))


if __name__ == "__main__":
    if sys.argv[1:] == ["--record"]:
        record()
    else:
        print(__doc__)
