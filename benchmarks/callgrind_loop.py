"""Instruction counts of the closed loop (valgrind's callgrind): a measure that load does not move.

On a shared machine wall and CPU times move with the neighbours' load; the number of instructions
a run executes does not.  This script runs each case under ``valgrind --tool=callgrind`` with
collection switched on only inside the ctypes calls into the C runtime (``ffi_call``), once for the
full length and once for 10 samples, and prints the difference per run and sample: instructions
(Ir), conditional branches and their mispredictions in callgrind's simple predictor model (no cache
simulation).

Cases (the paper's DSMC-2DOF unless said otherwise):

- ``serial linear``: ``eha_run_linear`` over the 40,000-sample paper trajectory on eq. (10);
- ``generic linear``: ``eha_run`` with the plant behind its ``eha_plant_t`` callbacks;
- ``batch linear``: ``eha_batch_run`` of 64 runs, per run and sample;
- ``serial twin`` / ``batch twin``: 2,000 samples of the twin (one run; 16 runs).

Run: ``python benchmarks/callgrind_loop.py [--case NAME ...]`` (needs valgrind).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

#: case -> (C function to collect in, samples per run, runs, the Python that makes the call)
CASES = {
    "serial linear": ("eha_run_linear", 40000, 1, "serial_linear"),
    "generic linear": ("eha_run", 40000, 1, "generic_linear"),
    "batch linear": ("eha_batch_run", 40000, 64, "batch_linear"),
    "serial twin": ("eha_run_twin", 2000, 1, "serial_twin"),
    "batch twin": ("eha_batch_run", 2000, 16, "batch_twin"),
}

CHILD = r"""
import sys
import numpy as np
from ehatrack.design.api import paper_designs
from ehatrack.experiment.trajectory import paper_trajectory
from ehatrack.model.discrete import paper_model
from ehatrack.runtime import binding, batch
from ehatrack.runtime.controller import Controller
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.twin import TwinPlant, default_params

what, n, runs = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
spec = paper_designs()["DSMC"]
model = paper_model()
ref = paper_trajectory(model.ts).r[:n].copy()
if what.endswith("linear"):
    plants = [LinearPlant(model, deadband=0.1, noise_std=0.05, seed=s) for s in range(runs)]
else:
    plants = [TwinPlant(default_params(), seed=s) for s in range(runs)]
if what.startswith("batch"):
    batch.simulate_batch([spec] * runs, plants, ref)
elif what == "generic_linear":
    plant = plants[0]
    plant.reset(ref[0]); ctl = Controller(spec); ctl.reset(ref[0], ref[0])
    binding.run_loop(ctl.handle, plant, ref, generic=True)
else:
    plant = plants[0]
    plant.reset(ref[0]); ctl = Controller(spec); ctl.reset(ref[0], ref[0])
    binding.run_loop(ctl.handle, plant, ref)
"""


def _events(what: str, n: int, runs: int) -> dict:
    """Callgrind's totals over every ctypes call (``ffi_call``) of one child run."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "cg.out"
        cmd = [
            "valgrind",
            "--tool=callgrind",
            "--cache-sim=no",
            "--branch-sim=yes",
            "--collect-atstart=no",
            "--toggle-collect=ffi_call*",
            f"--callgrind-out-file={out}",
            sys.executable,
            "-c",
            CHILD,
            what,
            str(n),
            str(runs),
        ]
        subprocess.run(cmd, check=True, capture_output=True)
        text = out.read_text()
    m = re.search(r"^summary:\s+(.*)$", text, re.M) or re.search(r"^totals:\s+(.*)$", text, re.M)
    events = re.search(r"^events:\s+(.*)$", text, re.M)
    if not m or not events:
        raise SystemExit(f"{what}: no totals in the callgrind output")
    return dict(zip(events.group(1).split(), (int(v) for v in m.group(1).split()), strict=True))


def count(case: str) -> dict:
    """Events per run-sample: a long run less a 10-sample one (set-up and calls cancel out)."""
    func, n, runs, what = CASES[case]
    long, short = _events(what, n, runs), _events(what, 10, runs)
    vals = {k: long[k] - short.get(k, 0) for k in long}
    per = (n - 10) * runs
    return {
        "case": case,
        "function": func,
        "samples": per,
        "ir": vals.get("Ir", 0) / per,
        "bc_miss": vals.get("Bcm", 0) / per,
        "bi_miss": vals.get("Bim", 0) / per,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", action="append", choices=sorted(CASES), help="case to count (default: all)")
    args = ap.parse_args()
    if not shutil.which("valgrind"):
        raise SystemExit("valgrind is not installed (apt-get install valgrind)")
    print(
        f"{'case':<16} {'C function':<16} {'samples':>9} {'Ir/sample':>10} {'cond. mispred.':>15} {'ind. mispred.':>14}"
    )
    for case in args.case or list(CASES):
        r = count(case)
        print(
            f"{r['case']:<16} {r['function']:<16} {r['samples']:>9} {r['ir']:>10.1f} "
            f"{r['bc_miss']:>15.3f} {r['bi_miss']:>14.3f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
