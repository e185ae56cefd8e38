"""Benchmark: the C loop's wake-up lateness beside cyclictest's, interleaved on this machine.

Three contenders at the same period (5 ms) and SCHED_FIFO priority, one after another in
each round (the order rotates from round to round) so that the load other people put on
a shared machine hits all of them alike:

* ``cyclictest -m -p P -i 5000 -h 20000 -q`` (rt-tests): what a user-space periodic
  thread can achieve here; it holds ``/dev/cpu_dma_latency`` at 0 us while it runs;
* ``eharun CONFIG`` (the standalone C loop, ``csrc/apps/eharun.c``) on ``sim:twin``;
* ``ehatrack run SPEC --io sim:twin`` (the same C loop in a thread of the Python
  process, which supervises it).

Per round and contender: lateness p50 / p99 / max (us), the p99 over the p99 of the
cyclictest segment next to it (the target of issue 17 is at most 1.5x), the machine's
load average and how busy its CPUs were during the segment (from ``/proc/stat``).  A loop's
round is marked ``!`` when its own latency check flagged it (its p99 beyond 1.5x the
wake-up latency it measured before its start: the machine changed under it).  The summary
gives the median over rounds and the range, and the median over the unflagged rounds.

    python benchmarks/bench_rt_latency.py                  # 5 rounds of 10 s each
    python benchmarks/bench_rt_latency.py --rounds 3 --seconds 5
    python benchmarks/bench_rt_latency.py --pin 1          # every contender on CPU 1 (taskset)

Needs root (or CAP_SYS_NICE and an rtprio limit) for SCHED_FIFO, as the loop and
cyclictest do; without it both run on the normal scheduler and the script says so.
cyclictest comes from Debian's rt-tests, installed with apt-get when missing and
permitted; otherwise the script stops with the reason.  eharun is compiled here with gcc.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from bench_realtime import cyclictest_result, ensure_cyclictest
from ehatrack.design.api import design_all
from ehatrack.spec.files import save_spec

ROOT = Path(__file__).resolve().parents[1]
PERIOD_US = 5000


def cpu_times() -> tuple[int, int]:
    """(busy, total) jiffies of all CPUs, from /proc/stat."""
    with open("/proc/stat") as f:
        fields = [int(x) for x in f.readline().split()[1:]]
    idle = fields[3] + fields[4]  # idle + iowait
    return sum(fields) - idle, sum(fields)


def build_eharun(folder: Path) -> Path:
    """eharun compiled from this tree (-O2), as a rig's computer would build it."""
    srcs = sorted(str(p) for p in (ROOT / "csrc" / "src").rglob("*.c"))
    exe = folder / "eharun"
    cmd = ["gcc", "-std=c99", "-O2", "-I", str(ROOT / "csrc" / "include"), "-I", str(ROOT / "csrc" / "src")]
    subprocess.run([*cmd, *srcs, str(ROOT / "csrc" / "apps" / "eharun.c"), "-o", str(exe), "-lm", "-lpthread"],
                   check=True)  # fmt: skip
    return exe


def prefix(pin: int | None) -> list[str]:
    return ["taskset", "-c", str(pin)] if pin is not None else []


def run_cyclictest(binary: str, seconds: float, priority: int, pin: int | None) -> dict:
    loops = int(seconds * 1e6 / PERIOD_US)
    cmd = [*prefix(pin), binary, "-m", "-q", "-t1", f"-i{PERIOD_US}", f"-l{loops}", "-h20000", f"-p{priority}"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    res = cyclictest_result(proc)
    if res is None:
        raise SystemExit("cyclictest gave no result")
    return res


def run_eharun(exe: Path, conf: Path, out: Path, pin: int | None) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run([*prefix(pin), str(exe), str(conf), "--out", str(out)], capture_output=True, text=True)
    if proc.returncode not in (0, 3):
        raise SystemExit(f"eharun failed ({proc.returncode}): {proc.stderr.strip()[-300:]}")
    doc = json.loads((out / "rt_summary.json").read_text())
    t = doc["timing"]
    return {"p50": t["lateness_p50_us"], "p99": t["lateness_p99_us"], "max": t["lateness_max_us"],
            "flagged": bool(doc["latency_check"]["exceeded"])}  # fmt: skip


def run_ehatrack(spec: Path, seconds: float, out: Path, rig: Path, pin: int | None) -> dict:
    cmd = [*prefix(pin), sys.executable, "-m", "ehatrack", "run", str(spec), "--io", "sim:twin", "--duration",
           f"{seconds:g}", "--out", str(out), "--rig", str(rig), "--json"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode not in (0, 3):
        raise SystemExit(f"ehatrack run failed ({proc.returncode}): {proc.stderr.strip()[-300:]}")
    doc = json.loads(proc.stdout)
    t = doc["timing"]
    return {"p50": t["lateness_p50_us"], "p99": t["lateness_p99_us"], "max": t["lateness_max_us"],
            "fifo": t["sched_fifo"], "cpu_latency": t["cpu_latency"],
            "flagged": bool((doc["latency_check"] or {}).get("exceeded"))}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5, help="rounds of the three contenders (5)")
    ap.add_argument("--seconds", type=float, default=10.0, help="seconds per contender and round (10)")
    ap.add_argument("--priority", type=int, default=80, help="SCHED_FIFO priority of every contender (80)")
    ap.add_argument("--pin", type=int, help="run every contender on this CPU (taskset -c)")
    args = ap.parse_args()
    if args.pin is not None and not shutil.which("taskset"):
        raise SystemExit("--pin needs taskset (util-linux)")
    ct, why = ensure_cyclictest()
    if ct is None:
        raise SystemExit(f"cyclictest: {why}")
    work = Path(tempfile.mkdtemp(prefix="bench_rt_latency_"))
    spec = save_spec(design_all()["DSMC"], work / "dsmc.toml")
    rig = work / "rig.toml"
    rig.write_text(f"[scheduling]\npriority = {args.priority}\nlock_memory = true\n")
    conf = work / "run.conf"
    subprocess.run([sys.executable, "-m", "ehatrack", "run", str(spec), "--io", "sim:twin", "--duration",
                    f"{args.seconds:g}", "--rig", str(rig), "--export-rt", str(conf)], check=True,
                   capture_output=True)  # fmt: skip
    exe = build_eharun(work)
    privileged = os.geteuid() == 0
    print(
        f"bench_rt_latency: {args.rounds} rounds x 3 contenders x {args.seconds:g} s at {PERIOD_US} us, "
        f"SCHED_FIFO {args.priority}{' (root)' if privileged else ' (not root: probably refused)'}"
        + (f", pinned to CPU {args.pin}" if args.pin is not None else ", not pinned")
        + f"; {os.cpu_count()} CPUs"
    )
    contenders = {
        "cyclictest": lambda r: run_cyclictest(ct, args.seconds, args.priority, args.pin),
        "eharun": lambda r: run_eharun(exe, conf, work / f"eharun{r}", args.pin),
        "ehatrack run": lambda r: run_ehatrack(spec, args.seconds, work / f"run{r}", rig, args.pin),
    }
    names = list(contenders)
    results: dict[str, list[dict]] = {n: [] for n in names}
    print(f"{'round':>5s} {'contender':14s} {'p50':>6s} {'p99':>6s} {'max':>7s}  {'load avg':>8s} {'CPU busy':>8s}")
    for r in range(args.rounds):
        order = names[r % 3 :] + names[: r % 3]
        for name in order:
            b0, t0 = cpu_times()
            res = contenders[name](r)
            b1, t1 = cpu_times()
            res["busy"] = (b1 - b0) / max(1, t1 - t0)
            res["load"] = os.getloadavg()[0]
            results[name].append(res)
            print(
                f"{r + 1:5d} {name:14s} {res['p50']:6.0f} {res['p99']:6.0f} {res['max']:7.0f}  {res['load']:8.2f} "
                f"{100 * res['busy']:7.0f}%" + ("  ! flagged by its latency check" if res.get("flagged") else "")
            )
    print()
    print("median over rounds (range); lateness in us; ratio: p99 over the same round's cyclictest p99")
    cyc = [x["p99"] for x in results["cyclictest"]]
    for rows in results.values():
        for x, c in zip(rows, cyc, strict=True):
            x["p99_cyc"] = c
    for name in names:
        rows = results[name]
        p50 = statistics.median(x["p50"] for x in rows)
        p99 = [x["p99"] for x in rows]
        mx = [x["max"] for x in rows]
        ratios = [a / c for a, c in zip(p99, cyc, strict=True) if c > 0]
        ratio = (
            f"; p99 ratio {statistics.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f})"
            if name != "cyclictest"
            else ""
        )
        kept = [a / x["p99_cyc"] for a, x in zip(p99, rows, strict=True) if not x.get("flagged") and x["p99_cyc"] > 0]
        if name != "cyclictest":
            flagged = sum(bool(x.get("flagged")) for x in rows)
            ratio += f"; {flagged} round(s) flagged" + (
                f", unflagged median {statistics.median(kept):.2f}" if kept and flagged else ""
            )
        print(
            f"  {name:14s} p50 {p50:5.0f}  p99 {statistics.median(p99):5.0f} ({min(p99):.0f}-{max(p99):.0f})  "
            f"max {statistics.median(mx):6.0f} ({min(mx):.0f}-{max(mx):.0f}){ratio}"
        )
    busy = [x["busy"] for rows in results.values() for x in rows]
    load = [x["load"] for rows in results.values() for x in rows]
    print(
        f"machine: load average {min(load):.2f}-{max(load):.2f}, CPUs {100 * min(busy):.0f}-{100 * max(busy):.0f} % "
        "busy during the segments (others' work included)"
    )
    print("target (issue 17): p99 within 1.5x of cyclictest's, for eharun and for ehatrack run")


if __name__ == "__main__":
    main()
