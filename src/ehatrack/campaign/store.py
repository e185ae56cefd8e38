"""Runs on disk: a Parquet dataset with one row per run, safe against a kill.

``DIR/runs.parquet`` is a folder of Parquet part files (the layout pandas,
pyarrow, Dask, Spark and DuckDB read as one table).  Each finished batch is
written as a new part under a temporary name and renamed into place, so a
part is either whole or absent: killing the campaign loses only the runs in
flight.  At the end of a campaign the parts are compacted into one file
(written, renamed, then the old parts removed; a kill in between leaves
duplicate rows that :func:`load_runs` drops by ``run_id``).

A folder has one writer: :class:`RunStore` holds an exclusive ``flock`` on
``DIR/campaign.lock`` while it lives, and writes who holds it (pid, host,
start time, command) into the file.  A second campaign on the same folder is
refused and told who; the kernel drops the lock of a process that dies, so a
lock file left by a killed campaign is taken over (and said so).  A part
that cannot be read (truncated by a full disk, damaged by a copy) is named;
``--resume`` moves it into ``runs.parquet/_damaged/`` (kept, and skipped by
Parquet readers, which ignore names starting with ``_``) and runs its rows again.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import time
import uuid
from pathlib import Path

from ehatrack.errors import EhatrackError

__all__ = ["RunStore", "DamagedPart", "load_runs", "RUNS_NAME", "LOCK_NAME", "DAMAGED_NAME"]

#: Name of the dataset folder inside a campaign's output folder.
RUNS_NAME = "runs.parquet"
#: The lock file of a campaign's output folder.
LOCK_NAME = "campaign.lock"
#: Where ``--resume`` keeps the parts it could not read (inside ``runs.parquet``).
DAMAGED_NAME = "_damaged"


def _parts(path: Path) -> list[Path]:
    return sorted(p for p in path.glob("part-*.parquet") if p.is_file())


class DamagedPart(EhatrackError):
    """A part file that cannot be read: ``part`` is its path, ``reason`` what the Parquet reader said."""

    def __init__(self, part: Path, reason: str):
        self.part, self.reason = part, reason
        super().__init__(
            f"{part.parent.name}/{part.name}: a damaged part file ({reason}); "
            "the same command with --resume moves it aside and runs its rows again"
        )


def _read_part(p: Path, columns=None):
    """One part file as a table; a damaged one is a :class:`DamagedPart` naming it."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.read_table(p, columns=columns)
    except (pa.ArrowException, OSError) as exc:
        reason = (str(exc).splitlines() or [type(exc).__name__])[0]
        raise DamagedPart(p, reason[:160]) from None


def _read_tables(path: Path):
    import pyarrow as pa

    if path.is_file():
        return _read_part(path)
    parts = _parts(path)
    if not parts:
        return None
    tables = [_read_part(p) for p in parts]
    return pa.concat_tables(tables, promote_options="default") if len(tables) > 1 else tables[0]


class _FolderLock:
    """An exclusive, non-blocking ``flock`` on ``out/campaign.lock`` with its holder written inside."""

    def __init__(self, out: Path):
        import fcntl

        self._fd: int | None = None
        self.path = out / LOCK_NAME
        self.previous: dict | None = None
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = _holder_text(_read_holder(fd))
            os.close(fd)
            raise EhatrackError(
                f"{out}: another campaign is writing there ({holder}); wait for it to end, or give another --out"
            ) from None
        self.previous = _read_holder(fd)  # left by a campaign that died: its lock went with it
        me = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "command": " ".join(sys.argv)[:400],
        }
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(me) + "\n").encode(), 0)
        os.fsync(fd)
        self._fd = fd

    def release(self) -> None:
        """Clear the holder and drop the lock (closing the file drops it too, as does the process's end)."""
        if self._fd is not None:
            os.ftruncate(self._fd, 0)
            os.close(self._fd)
            self._fd = None

    __del__ = release  # a store dropped without close() (an exception) frees the folder too


def _read_holder(fd: int) -> dict | None:
    try:
        doc = json.loads(os.pread(fd, 4096, 0).decode(errors="replace") or "null")
    except ValueError:
        return None
    return doc if isinstance(doc, dict) else None


def _holder_text(h: dict | None) -> str:
    if not h:
        return "holder not yet written"
    return f"pid {h.get('pid', '?')} on {h.get('host', '?')}, started {h.get('started', '?')}"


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
        #: Lines worth telling the user (a lock taken over, damaged parts moved aside).
        self.notes: list[str] = []
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise EhatrackError(f"--out {self.out}: cannot create it ({exc.strerror or exc})") from None
        self._lock: _FolderLock | None = _FolderLock(self.out)  # before anything in the folder is looked at
        try:
            self._open(resume)
        except BaseException:
            self.close()
            raise

    def _open(self, resume: bool) -> None:
        assert self._lock is not None
        if self._lock.previous:
            self.notes.append(
                f"took over {self._lock.path.name} from a campaign that is no longer running "
                f"({_holder_text(self._lock.previous)})"
            )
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
        self._ids: set[str] = set()
        for p in _parts(self.path):  # every part read once: a damaged one is moved aside, its runs run again
            try:
                self._ids.update(_read_part(p).column("run_id").to_pylist())
            except DamagedPart as exc:
                aside = self.path / DAMAGED_NAME
                aside.mkdir(exist_ok=True)
                os.replace(p, aside / p.name)
                self.notes.append(
                    f"{RUNS_NAME}/{p.name} is damaged ({exc.reason}): moved to {RUNS_NAME}/{DAMAGED_NAME}/; "
                    "its runs run again"
                )

    def close(self) -> None:
        """Release the folder's lock (also released when the process ends, however it ends)."""
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def stored_ids(self) -> set[str]:
        """Run ids already stored (read when the store was opened, plus those appended since)."""
        return set(self._ids)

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
        self._ids.update(r["run_id"] for r in rows)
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
