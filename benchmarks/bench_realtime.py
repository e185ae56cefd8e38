"""Benchmark: the 5 ms loop against the free-running HIL twin, C executor and Python loop, beside cyclictest.

Each loop runs against ``ehatrack hil`` (the free-running twin, its own
process, 1 ms sub-steps) while ``cyclictest`` (rt-tests) measures the same
machine in the same run at the same period and priority: one measuring
thread, ``-i`` the sample period, ``-p`` the loop's SCHED_FIFO priority,
``-m`` locked memory, a 1 us histogram.  Printed per loop: wake-up lateness
p50 / p99 / max, compute time, overruns, lost samples, and the ratio of its
p99 to cyclictest's p99 in that run; then the tracking RMSE on the
free-running twin beside the batch run of the same spec on the same twin
(``simulate``), and their ratio.

Targets (issue #8): the C loop's p99 within 1.2x of cyclictest's, zero
overruns, RMSE within 5 % of the batch run.

    python benchmarks/bench_realtime.py            # 10 minutes per loop
    python benchmarks/bench_realtime.py --quick    # 60 s per loop

Without root (or CAP_SYS_NICE) neither the loops nor cyclictest get
SCHED_FIFO; the script says so.  cyclictest is installed with apt-get when
missing and permitted; otherwise its column is skipped with a line saying why.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ehatrack.design.api import design_all
from ehatrack.experiment.trajectory import paper_trajectory
from ehatrack.realtime.executor import parse_io
from ehatrack.realtime.loop import UdpPlantIO, run_realtime
from ehatrack.realtime.rig import RigConfig
from ehatrack.realtime.rigrun import RigRun
from ehatrack.runtime.simulate import simulate
from ehatrack.twin import TwinPlant

START_MM = 10.0
SEED = 1


def ensure_cyclictest() -> tuple[str | None, str]:
    """The cyclictest binary, installing rt-tests if missing and permitted; else (None, why)."""
    path = shutil.which("cyclictest")
    if path:
        return path, ""
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        return None, "rt-tests is not installed and this user cannot apt-get install it"
    proc = subprocess.run(
        ["apt-get", "install", "-y", "-qq", "rt-tests"],
        capture_output=True,
        text=True,
        env=dict(os.environ, DEBIAN_FRONTEND="noninteractive"),
    )
    path = shutil.which("cyclictest")
    if path:
        return path, ""
    return None, f"apt-get install rt-tests failed: {(proc.stderr or proc.stdout).strip().splitlines()[-1:]}"


def start_cyclictest(binary: str, seconds: float, period_us: int, priority: int) -> subprocess.Popen:
    loops = int(seconds * 1e6 / period_us)
    cmd = [binary, "-m", "-q", "-t1", f"-i{period_us}", f"-l{loops}", "-h20000"]
    if priority > 0:
        cmd.append(f"-p{priority}")
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def cyclictest_result(proc: subprocess.Popen) -> dict | None:
    out, err = proc.communicate(timeout=120)
    hist = {}
    for line in out.splitlines():
        m = re.match(r"^(\d{6})\s+(\d+)", line)
        if m:
            hist[int(m.group(1))] = int(m.group(2))
    mx = re.search(r"# Max Latencies:\s+(\d+)", out)
    if not hist:
        print(f"cyclictest produced no histogram: {err.strip()[:200]}")
        return None
    lat = np.array(sorted(hist))
    cnt = np.array([hist[v] for v in lat])
    cum = np.cumsum(cnt) / cnt.sum()

    def pct(p):
        return float(lat[np.searchsorted(cum, p / 100.0)])

    return {"p50": pct(50), "p99": pct(99), "max": float(mx.group(1)) if mx else float(lat[cnt > 0].max())}


def free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def start_hil(port: int, priority: int) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "ehatrack", "hil", "--port", str(port), "--seed", str(SEED)]
    cmd += ["--priority", str(priority)]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    lines = []
    for _ in range(5):  # its wake-up latency line, then "serving ..."
        lines.append(proc.stderr.readline())
        print(f"  hil: {lines[-1].rstrip()}")
        if "serving" in lines[-1]:
            return proc
    raise SystemExit(f"the HIL server did not start: {''.join(lines)}")


def stop(proc: subprocess.Popen) -> None:
    proc.terminate()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()


def rmse(r, y) -> float:
    ok = np.isfinite(y)
    return float(np.sqrt(np.mean((r[ok] - y[ok]) ** 2)))


class _Done(Exception):
    """The C executor only (--no-python)."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="60 s per loop instead of 10 minutes")
    ap.add_argument("--seconds", type=float, help="seconds per loop (overrides --quick)")
    ap.add_argument("--priority", type=int, default=80, help="SCHED_FIFO priority of loops and cyclictest")
    ap.add_argument("--controller", default="DSMC", choices=("DSMC", "LQR", "PID"))
    ap.add_argument("--profile", default="rig", choices=("rig", "desktop"), help="the C executor's profile")
    ap.add_argument("--no-python", action="store_true", help="the C executor only")
    args = ap.parse_args()
    seconds = args.seconds or (60.0 if args.quick else 600.0)
    spec0 = design_all()[args.controller]
    ts = spec0.ts
    period_us = round(ts * 1e6)
    traj = paper_trajectory(ts, start=START_MM)
    reps = int(np.ceil(seconds / traj.duration))
    ref = np.tile(traj.r, reps)[: round(seconds / ts)]  # the 200 s trajectory, repeated for long runs
    ct, why = ensure_cyclictest()
    print(f"bench_realtime: {args.controller}, {seconds:g} s per loop at {ts * 1e3:g} ms, priority {args.priority}")
    if ct is None:
        print(f"cyclictest: skipped ({why})")
    port = free_port()
    hil = start_hil(port, args.priority)
    rows = []
    try:
        # --- the C executor (ehatrack run) -------------------------------------------
        out = Path(tempfile.mkdtemp(prefix="bench_rt_"))
        rig = RigConfig(priority=args.priority)
        run = RigRun(spec0, parse_io(f"udp:127.0.0.1:{port}"), ref, out, rig=rig, profile=args.profile)
        run.measure()
        for note in run.notes:
            print(f"  run: {note}")
        ctp = start_cyclictest(ct, seconds, period_us, args.priority) if ct else None
        res = run.run()
        cyc_c = cyclictest_result(ctp) if ctp else None
        s = res.stats
        log = res.log
        n = ref.size
        rows.append(
            dict(
                loop="C executor",
                p50=s.lateness_p50_us,
                p99=s.lateness_p99_us,
                max=s.lateness_max_us,
                compute=s.compute_max_us,
                compute_mean=s.compute_mean_us,
                overruns=s.overruns,
                lost=s.lost + s.stale,
                rmse=rmse(log["r"][:n], log["y"][:n]),
                cyc=cyc_c,
                fifo=s.sched_fifo,
                fault=res.doc["faults"],
            )
        )
        time.sleep(0.5)
        if args.no_python:
            raise _Done
        # --- the Python loop (ehatrack realtime) -------------------------------------
        ctp = start_cyclictest(ct, seconds, period_us, args.priority) if ct else None
        fifo = False
        if args.priority > 0:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.priority))
                fifo = True
            except (PermissionError, OSError):
                pass
        try:
            py = run_realtime(run.spec, UdpPlantIO("127.0.0.1", port, timeout=0.5), ref)
        finally:
            if fifo:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        cyc_p = cyclictest_result(ctp) if ctp else None
        rows.append(
            dict(
                loop="Python loop",
                p50=float(np.percentile(py.lateness_us, 50)),
                p99=float(np.percentile(py.lateness_us, 99)),
                max=float(py.lateness_us.max()),
                compute=float(py.compute_us.max()),
                compute_mean=float(py.compute_us.mean()),
                overruns=py.overruns,
                lost=0,
                rmse=rmse(py.r, py.y),
                cyc=cyc_p,
                fifo=fifo,
                fault=[],
            )
        )
    except _Done:
        pass
    finally:
        stop(hil)
    # --- the batch run of the same spec on the same twin ---------------------------------
    t0 = time.perf_counter()
    batch = simulate(run.spec, TwinPlant(seed=SEED), ref)
    t_batch = time.perf_counter() - t0
    rmse_batch = rmse(batch.r, batch.y)

    print()
    print(
        f"{'':14s} {'lateness p50':>12s} {'p99':>7s} {'max':>8s}   {'cyclictest p50':>14s} {'p99':>5s} {'max':>6s}"
        f"   {'p99 ratio':>9s}  {'compute mean/max':>16s}  {'overruns':>8s} {'lost':>5s}  {'RMSE':>7s}"
    )
    for r in rows:
        c = r["cyc"]
        cyc = f"{c['p50']:14.0f} {c['p99']:5.0f} {c['max']:6.0f}" if c else f"{'skipped':>14s} {'':5s} {'':6s}"
        ratio = f"{r['p99'] / c['p99']:9.2f}" if c and c["p99"] > 0 else f"{'-':>9s}"
        print(
            f"{r['loop']:14s} {r['p50']:9.0f} us {r['p99']:7.0f} {r['max']:8.0f}   {cyc}   {ratio}  "
            f"{r['compute_mean']:7.1f}/{r['compute']:<8.1f}  {r['overruns']:8d} {r['lost']:5d}  {r['rmse']:7.4f}"
        )
    print(f"{'batch run':14s} {'':55s}{'':>36s}{'':16s}{rmse_batch:7.4f}  ({t_batch:.2f} s of C for {seconds:g} s)")
    print()
    for r in rows:
        print(
            f"{r['loop']}: RMSE {r['rmse']:.4f} mm vs batch {rmse_batch:.4f} mm: ratio {r['rmse'] / rmse_batch:.3f}; "
            f"SCHED_FIFO {'yes' if r['fifo'] else 'no'}" + (f"; FAULT {r['fault']}" if r["fault"] else "")
        )
    c = rows[0]
    verdict = [
        f"C p99/cyclictest p99 {c['p99'] / c['cyc']['p99']:.2f} (target <= 1.2)" if c["cyc"] else "no cyclictest",
        f"overruns {c['overruns']} (target 0)",
        f"RMSE ratio {c['rmse'] / rmse_batch:.3f} (target within 5 %)",
    ]
    print("targets: " + "; ".join(verdict))
    print("lateness and compute in us; RMSE in mm on the measured position over the whole run.")


if __name__ == "__main__":
    main()
