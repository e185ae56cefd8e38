"""Runs on disk: a Parquet dataset with one row per run, safe against a kill.

``DIR/runs.parquet`` is a folder of Parquet part files (the layout pandas,
pyarrow, Dask, Spark and DuckDB read as one table).  Each finished batch is
written as a new part under a temporary name and renamed into place, so a
part is either whole or absent: killing the campaign loses only the runs in
flight.  At the end of a campaign the parts are compacted into one file
(written, renamed, then the old parts removed; a kill in between leaves
duplicate rows that :func:`load_runs` drops by ``run_id``).
"""

from __future__ import annotations

import os
import time
import uuid
from pathlib import Path

from ehatrack.errors import EhatrackError

__all__ = ["RunStore", "load_runs", "RUNS_NAME"]

#: Name of the dataset folder inside a campaign's output folder.
RUNS_NAME = "runs.parquet"


def _parts(path: Path) -> list[Path]:
    return sorted(p for p in path.glob("part-*.parquet") if p.is_file())


def _read_tables(path: Path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    if path.is_file():
        return pq.read_table(path)
    parts = _parts(path)
    if not parts:
        return None
    tables = [pq.read_table(p) for p in parts]
    return pa.concat_tables(tables, promote_options="default") if len(tables) > 1 else tables[0]


def load_runs(path):
    """Every stored run as a pandas DataFrame, one row per ``run_id``.

    Parameters
    ----------
    path : str or Path
        A campaign's output folder, or its ``runs.parquet``.

    Returns
    -------
    pandas.DataFrame
        Columns ``run_id``, ``campaign``, ``controller``, ``trajectory``,
        ``point``, ``draw``, ``seed``, ``spec_hash``, ``ehatrack_version``,
        ``error`` (None for a run that ran), ``wall_s``, ``worker``,
        ``factor.*``, ``plant.*``, ``design.*`` and one column per metric.
    """
    path = Path(path)
    if path.is_dir() and path.name != RUNS_NAME and (path / RUNS_NAME).exists():
        path = path / RUNS_NAME
    if not path.exists():
        raise EhatrackError(f"no campaign results at {path}")
    table = _read_tables(path)
    if table is None:
        import pandas as pd

        return pd.DataFrame({"run_id": pd.Series([], dtype="string")})
    df = table.to_pandas()
    return df.drop_duplicates("run_id", keep="last").reset_index(drop=True)


class RunStore:
    """Append-only store of run rows under ``out/runs.parquet``.

    Parameters
    ----------
    out : Path
        The campaign's output folder (created).
    resume : bool
        Continue the runs stored there; without it an existing store is an error.
    """

    def __init__(self, out, resume: bool = False):
        self.out = Path(out)
        self.path = self.out / RUNS_NAME
        if self.path.exists() and not resume and (self.path.is_file() or _parts(self.path)):
            raise EhatrackError(
                f"{self.path} already holds runs: pass --resume to continue that campaign, or choose another --out"
            )
        if self.path.is_file():
            raise EhatrackError(f"{self.path} is a file; a campaign stores its runs in a folder of that name")
        self.path.mkdir(parents=True, exist_ok=True)
        for tmp in self.path.glob(".tmp-*"):  # the remains of a write that was killed
            tmp.unlink(missing_ok=True)
        self._n = 0

    def stored_ids(self) -> set[str]:
        """Run ids already stored."""
        import pyarrow.parquet as pq

        ids: set[str] = set()
        for p in _parts(self.path):
            ids.update(pq.read_table(p, columns=["run_id"]).column("run_id").to_pylist())
        return ids

    def _write(self, table, name: str) -> Path:
        import pyarrow.parquet as pq

        tmp = self.path / f".tmp-{uuid.uuid4().hex}"
        pq.write_table(table, tmp)
        final = self.path / name
        os.replace(tmp, final)
        return final

    def append(self, rows: list[dict], schema) -> Path | None:
        """Write ``rows`` (dicts with ``schema``'s columns) as one new part."""
        import pyarrow as pa

        if not rows:
            return None
        self._n += 1
        table = pa.Table.from_pylist(rows, schema=schema)
        return self._write(table, f"part-{time.time_ns():020d}-{os.getpid()}-{self._n:06d}.parquet")

    def compact(self) -> None:
        """Merge the parts into one (kill-safe: old parts go only after the new one is in place)."""
        parts = _parts(self.path)
        if len(parts) <= 1:
            return
        table = _read_tables(self.path)
        # keep the last row of each run id (duplicates only come from an interrupted compaction)
        ids = table.column("run_id")
        idx = {rid: i for i, rid in enumerate(ids.to_pylist())}
        if len(idx) < table.num_rows:
            table = table.take(sorted(idx.values()))
        self._write(table, f"part-{time.time_ns():020d}-{os.getpid()}-compacted.parquet")
        for p in parts:
            p.unlink(missing_ok=True)
