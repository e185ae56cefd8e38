"""ControllerSpec files and the generated C header."""

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ehatrack import EhatrackError
from ehatrack.design.api import design_all
from ehatrack.runtime.controller import Controller
from ehatrack.spec.cheader import spec_to_c_header
from ehatrack.spec.controller_spec import ControllerSpec, Limits
from ehatrack.spec.files import load_spec, save_spec

ROOT = Path(__file__).resolve().parents[1]
SPECS = design_all()


@pytest.mark.parametrize("name", ["DSMC", "LQR", "PID"])
@pytest.mark.parametrize("ext", [".toml", ".json"])
def test_round_trip(tmp_path, name, ext):
    spec = SPECS[name]
    path = save_spec(spec, tmp_path / f"s{ext}")
    back = load_spec(path)
    assert back.kind == spec.kind and back.name == spec.name and back.preview == spec.preview
    for f in ("k", "c", "observer_gain", "ff_b", "ff_a"):
        assert np.array_equal(getattr(back, f), getattr(spec, f))
    assert back.k_sw == spec.k_sw and back.limits == spec.limits
    # the same numbers drive the same C controller
    a, b = Controller(spec), Controller(back)
    a.reset(0, 0)
    b.reset(0, 0)
    for k in range(50):
        assert a.step(0.1 * k, 0.2 * k) == b.step(0.1 * k, 0.2 * k)


def _write(tmp_path, text, ext=".toml"):
    p = tmp_path / f"bad{ext}"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "text,msg",
    [
        ("[controller\nkind=", "not valid TOML"),
        ('[controller]\nkind = "state"\nts = 0.005\n', "model"),
        ('[controller]\nkind = "fuzzy"\nts = 0.005\n', "kind"),
        ('[controller]\nkind = "pid"\nts = -1.0\n[pid]\nkp = 1.0\n', "ts"),
        ('[controller]\nkind = "pid"\nts = 0.005\n', "missing key pid.kp"),
        ('[controller]\nkind = "pid"\nts = 0.005\n[pid]\nkp = "big"\n', "must be a number"),
        ('[controller]\nkind = "pid"\nts = 0.005\n[pid]\nkp = 1.0\n[limits]\nu_min = 5.0\nu_max = 1.0\n', "u_min"),
        ('[controller]\nkind = "pid"\nts = 0.005\n[pid]\nkp = 1.0\n[limits]\nvolts = 5\n', "unknown"),
        (
            '[controller]\nkind = "pid"\nts = 0.005\n[pid]\nkp = 1.0\n[feedforward]\nb = [1.0]\na = [1.0, -1.0]\n',
            "z = 1",
        ),
    ],
)
def test_malformed_spec_files(tmp_path, text, msg):
    with pytest.raises(EhatrackError, match=msg):
        load_spec(_write(tmp_path, text))


def test_wrong_gain_length_and_extension(tmp_path):
    d = SPECS["LQR"].to_dict()
    d["law"]["k"] = [1.0, 2.0]
    p = tmp_path / "x.json"
    p.write_text(json.dumps(d))
    with pytest.raises(EhatrackError, match=r"law.k has 2 entries"):
        load_spec(p)
    with pytest.raises(EhatrackError, match=r".toml or .json"):
        save_spec(SPECS["LQR"], tmp_path / "x.yaml")
    with pytest.raises(EhatrackError, match="no such"):
        load_spec(tmp_path / "missing.toml")


def test_spec_arrays_are_copies():
    k = np.array([0.6, -0.4, 0.08])
    s = SPECS["LQR"]
    spec = ControllerSpec(
        name="x",
        kind="state",
        ts=s.ts,
        model=s.model,
        observer_gain=s.observer_gain,
        k=k,
        c=np.zeros(3),
        ff_b=s.ff_b,
        ff_a=s.ff_a,
        preview=2,
    )
    k[0] = 99.0
    assert spec.k[0] == 0.6
    with pytest.raises(ValueError):
        spec.k[0] = 1.0
    with pytest.raises(EhatrackError):
        Limits(u_min=-1, u_max=1, u_fault=5)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
@pytest.mark.parametrize("dob", [False, True])
def test_c_header_compiles_and_runs_like_the_binding(tmp_path, dob):
    from ehatrack.design.api import DesignParams

    spec = design_all(None, DesignParams(disturbance_noise=0.01))["DSMC"] if dob else SPECS["DSMC"]
    assert spec.disturbance == dob
    (tmp_path / "dsmc_config.h").write_text(spec_to_c_header(spec))
    main = tmp_path / "main.c"
    main.write_text("""
#include <stdio.h>
#include "eha/control/controller.h"
#include "dsmc_config.h"
int main(void) {
    static eha_controller_t ctl;
    if (eha_controller_init(&ctl, &EHA_CONFIG_DSMC) != EHA_OK) return 1;
    eha_controller_reset(&ctl, 0.0, 0.0);
    for (int k = 0; k < 40; ++k) printf("%.17g\\n", eha_controller_step(&ctl, 0.05 * k, 0.1 * k));
    return EHA_CONFIG_DSMC_PREVIEW == 2 ? 0 : 2;
}
""")
    srcs = sorted(str(p) for p in (ROOT / "csrc" / "src").rglob("*.c"))
    exe = tmp_path / "main"
    subprocess.run(
        [
            "gcc",
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-I",
            str(ROOT / "csrc" / "include"),
            "-I",
            str(ROOT / "csrc" / "src"),
            "-I",
            str(tmp_path),
            str(main),
            *srcs,
            "-lm",
            "-o",
            str(exe),
        ],
        check=True,
    )
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
    ctl = Controller(spec)
    ctl.reset(0.0, 0.0)
    expect = [ctl.step(0.05 * k, 0.1 * k) for k in range(40)]
    assert np.allclose([float(x) for x in out], expect, rtol=1e-12, atol=1e-12)
