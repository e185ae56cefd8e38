"""Benchmark: reading a 400,000-row lab CSV file (t, u, y), ehatrack's loader against its peers.

Sides, all in the same run, timed alike (interleaved rounds, same repetitions, min / median /
max; see ``timing.py``):

- ``ehatrack.ident.load_csv``: the header checks, pandas' C parser, the signal checks (finite
  values, uniform time stamps) and the ``IOData`` it returns;
- ``pandas.read_csv`` alone (what a user would call; no checks);
- ``numpy.loadtxt`` (numpy's C parser since 1.23: the loader's option without pandas);
- the row-by-row reader on Python's ``csv`` module: the loader before pandas (it stays as the
  fallback that names the line and column of a bad cell).

Then the same file written as European lab software writes it (``;`` between columns, decimal
commas): ehatrack (``delimiter=";", decimal=","``) against ``pandas.read_csv(sep=";",
decimal=",")``.  Peak memory (max RSS) of one read in a fresh interpreter per side closes the
run.  Run: ``.venv/bin/python benchmarks/bench_data.py [--rows N] [--repeats N]``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from ehatrack.ident.data import _header, _slow_table, load_csv
from timing import Side, interleaved, line, ratio_line

TARGET_SPEEDUP = 10.0


def write_files(folder: Path, rows: int) -> tuple[Path, Path]:
    """The same record, comma-separated and as ';' with decimal commas."""
    rng = np.random.default_rng(0)
    t = np.arange(rows) * 0.005
    u = rng.standard_normal(rows)
    y = np.cumsum(u) * 0.01
    table = np.column_stack([t, u, y])
    plain, euro = folder / "data.csv", folder / "data_semicolon.csv"
    np.savetxt(plain, table, delimiter=",", header="t,u,y", comments="", fmt="%.9g")
    euro.write_text(plain.read_text().replace(",", ";").replace(".", ","))
    return plain, euro


def old_reader(path: Path):
    """The loader before pandas: csv module rows, float() per cell."""
    raw = path.read_bytes()
    header, _ = _header(raw, path, ",", ".")
    return _slow_table(raw, path, header, ",", ".")


PEAK = """
import sys
def hwm():  # the peak resident set of this process (an exec'd child starts its own, unlike ru_maxrss)
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmHWM")) / 1024
kind, path = sys.argv[1], sys.argv[2]
from pathlib import Path
import numpy as np, pandas as pd
from ehatrack.ident.data import load_csv, _header, _slow_table
base = hwm()
if kind == "ehatrack":
    load_csv(path)
elif kind == "pandas":
    pd.read_csv(path)
elif kind == "numpy":
    np.loadtxt(path, delimiter=",", skiprows=1)
else:
    raw = Path(path).read_bytes()
    _slow_table(raw, Path(path), _header(raw, Path(path), ",", ".")[0], ",", ".")
print(hwm(), base)
"""


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rows", type=int, default=400_000, help="rows of the file (default 400000)")
    ap.add_argument("--repeats", type=int, default=5, help="timed repetitions of every side (default 5)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        plain, euro = write_files(Path(tmp), args.rows)
        ours = Side("ehatrack load_csv (checks + IOData)", lambda: load_csv(plain))
        sides = [
            ours,
            Side("pandas.read_csv (no checks)", lambda: pd.read_csv(plain)),
            Side("numpy.loadtxt", lambda: np.loadtxt(plain, delimiter=",", skiprows=1)),
            Side("csv module row by row (the loader before)", lambda: old_reader(plain)),
        ]
        euro_ours = Side(
            "ehatrack load_csv(delimiter=';', decimal=',')", lambda: load_csv(euro, delimiter=";", decimal=",")
        )
        euro_pd = Side("pandas.read_csv(sep=';', decimal=',')", lambda: pd.read_csv(euro, sep=";", decimal=","))
        interleaved([*sides, euro_ours, euro_pd], args.repeats)
        data = ours.result
        ref = sides[1].result.to_numpy()
        assert np.array_equal(data.u, ref[:, 1]) and np.array_equal(data.y, ref[:, 2])
        assert np.array_equal(euro_ours.result.y, data.y), "the ';' file reads to other numbers"
        assert np.array_equal(sides[3].result, ref) and np.array_equal(sides[2].result, ref)

        print(f"CSV file of {args.rows} rows (t, u, y; {plain.stat().st_size / 1e6:.1f} MB); {args.repeats} rounds")
        print("(min / median / max CPU time of the process)")
        for s in [*sides, euro_ours, euro_pd]:
            print(line(s, per=args.rows, per_unit="row"))
        print("ratio peer / ehatrack (per round, min - max):")
        for s in sides[1:]:
            print(ratio_line(s, ours))
        print(ratio_line(euro_pd, euro_ours))
        speedup = sides[3].stats[1] / ours.stats[1]
        print(
            f"  target: >= {TARGET_SPEEDUP:g}x faster than the loader before: "
            f"{'met' if speedup >= TARGET_SPEEDUP else 'MISSED'} ({speedup:.1f}x, medians)"
        )
        print("peak memory of one read (VmHWM of a fresh interpreter; after its imports in brackets):")
        for kind in ("ehatrack", "pandas", "numpy", "csv module"):
            out = subprocess.run([sys.executable, "-c", PEAK, kind, str(plain)], capture_output=True, text=True)
            peak, base = (float(x) for x in out.stdout.split())
            print(f"  {kind:<12s} {peak:7.0f} MB  (imports {base:.0f} MB)")


if __name__ == "__main__":
    main()
