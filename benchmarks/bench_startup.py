"""Start-up: every ``--help``, the first line of ``reproduce`` and ``reproduce`` in all.

Targets (issue 10, 12): each ``--help`` <= 0.3 s, the first line of ``reproduce``
<= 1 s, ``make demo``'s ``reproduce`` (twin, every figure, report.html) <= 2 s.
Peers on the same machine, same repetitions: the bare interpreter (``python -c
pass``, the floor of any Python CLI) and ``import control`` (what every command
paid before its imports were made lazy).  min / median / max of wall time.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EHATRACK = [sys.executable, "-m", "ehatrack.cli"]
REPEAT = int(os.environ.get("BENCH_REPEAT", "5"))


def _wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    return time.perf_counter() - t0


def _first_line(cmd: list[str]) -> tuple[float, float]:
    """Seconds to the first line on stderr, and to the end."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    assert p.stderr is not None
    p.stderr.readline()
    first = time.perf_counter() - t0
    p.stderr.read()
    p.wait()
    if p.returncode:
        raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode})")
    return first, time.perf_counter() - t0


def _stats(xs: list[float]) -> str:
    return f"min {min(xs):6.3f}  median {statistics.median(xs):6.3f}  max {max(xs):6.3f} s"


def _commands() -> list[list[str]]:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
    import argparse

    from ehatrack.cli import build_parser

    def walk(parser, prefix=()):
        for a in parser._actions:
            if isinstance(a, argparse._SubParsersAction):
                for name, sub in a.choices.items():
                    yield [*prefix, name]
                    yield from walk(sub, (*prefix, name))

    return [[], *walk(build_parser())]


def main() -> None:
    print(f"start-up, {REPEAT} runs each, wall time")
    base = [_wall([sys.executable, "-c", "pass"]) for _ in range(REPEAT)]
    ctl = [_wall([sys.executable, "-c", "import control"]) for _ in range(REPEAT)]
    print(f"  {'python -c pass (floor)':36s} {_stats(base)}")
    label = 'python -c "import control" (before)'
    print(f"  {label:36s} {_stats(ctl)}")
    worst = 0.0
    for cmd in _commands():
        xs = [_wall([*EHATRACK, *cmd, "--help"]) for _ in range(REPEAT)]
        worst = max(worst, statistics.median(xs))
        print(f"  {'ehatrack ' + ' '.join(cmd) + ' --help':36s} {_stats(xs)}")
    firsts, totals = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(REPEAT):
            f, t = _first_line([*EHATRACK, "reproduce", "--out", str(Path(tmp) / str(i))])
            firsts.append(f)
            totals.append(t)
    print(f"  {'reproduce: first line':36s} {_stats(firsts)}")
    print(f"  {'reproduce --out DIR (make demo)':36s} {_stats(totals)}")
    print(
        f"targets: --help <= 0.3 s (worst median {worst:.3f}); first line <= 1 s (median "
        f"{statistics.median(firsts):.3f}); reproduce <= 2 s (median {statistics.median(totals):.3f}); "
        f"--help / interpreter floor {worst / statistics.median(base):.1f}x; "
        f"import control alone / worst --help {statistics.median(ctl) / worst:.1f}x"
    )


if __name__ == "__main__":
    main()
