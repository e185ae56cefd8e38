"""Input/output data sets for identification: loading, checks, detrending, splitting.

An :class:`IOData` holds one single-input single-output record sampled at a
uniform sample time.  It is immutable: every operation returns a new object,
and the arrays a caller passes in are copied, never modified.

Units follow the project conventions (u in V, y in mm, time in s) but nothing
here depends on them.
"""

from __future__ import annotations

import csv
import io
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.extras import require
from ehatrack.readfile import MAX_DATA_BYTES, read_bytes, regular_file
from ehatrack.schema import MAX_SAMPLES

__all__ = [
    "IOData",
    "from_arrays",
    "load_csv",
    "load_mat",
    "load_parquet",
    "load_data",
    "detrend",
    "split",
    "check_sample_time",
]

#: Relative tolerance on the spacing of time stamps (fraction of the sample time).
TIME_RTOL = 1e-3
#: Largest magnitude of a sample: squares of sums of N samples must stay finite.
MAX_MAGNITUDE = 1e100


def _as_signal(x, name: str) -> np.ndarray:
    try:
        arr = np.array(x, dtype=float, copy=True)
    except (TypeError, ValueError):
        raise EhatrackError(f"{name} must be a sequence of numbers") from None
    arr = np.squeeze(arr) if arr.ndim > 1 else arr
    if arr.ndim != 1:
        raise EhatrackError(f"{name} must be a 1-D signal, got shape {np.shape(x)}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise EhatrackError(
            f"{name} has {bad.size} non-finite value(s) (NaN or inf), first at sample {bad[0]}; "
            "remove or interpolate them before identification"
        )
    big = np.flatnonzero(np.abs(arr) > MAX_MAGNITUDE)
    if big.size:
        raise EhatrackError(
            f"{name} holds {arr[big[0]]:.3g} at sample {big[0]}: values beyond {MAX_MAGNITUDE:.0e} overflow the "
            "estimators' sums of squares; rescale the signal (e.g. to V and mm)"
        )
    arr.setflags(write=False)
    return arr


def check_sample_time(t, rtol: float = TIME_RTOL) -> float:
    """Check that time stamps increase uniformly and return the sample time.

    Parameters
    ----------
    t : array_like
        Time stamps, s.
    rtol : float, optional
        Largest allowed deviation of a step from the mean step, as a fraction
        of the sample time.

    Returns
    -------
    float
        The sample time ``(t[-1] - t[0]) / (N - 1)``, s.

    Raises
    ------
    EhatrackError
        If there are fewer than two stamps, a stamp is not finite, time does
        not increase, or the spacing is not uniform.
    """
    t = _as_signal(t, "the time column")
    if t.size < 2:
        raise EhatrackError("need at least two time stamps to find the sample time")
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        k = bad[0]
        raise EhatrackError(f"time must increase: sample {k + 1} has t = {t[k + 1]:g} s after t = {t[k]:g} s")
    ts = (t[-1] - t[0]) / (t.size - 1)
    dev = np.abs(dt - ts)
    k = int(np.argmax(dev))
    if dev[k] > rtol * ts:
        raise EhatrackError(
            f"the sample time is not uniform: step {k} (t = {t[k]:g} -> {t[k + 1]:g} s) is "
            f"{dt[k]:g} s against a mean of {ts:g} s; resample the data to a uniform grid"
        )
    return float(ts)


@dataclass(frozen=True)
class IOData:
    """A uniformly sampled SISO record ``(u, y)``.

    Parameters
    ----------
    u : ndarray
        Input samples (e.g. valve command, V).
    y : ndarray
        Output samples (e.g. position, mm).
    ts : float
        Sample time, s.
    t0 : float, optional
        Time of the first sample, s.
    input_name, output_name : str, optional
        Column names, used in reports.
    u_offset, y_offset : float, optional
        Offsets removed by :func:`detrend` (the operating point), same units
        as ``u`` and ``y``.
    extra : dict, optional
        Further named signals of the same length (e.g. the reference ``r`` of
        a closed-loop experiment).
    """

    u: np.ndarray
    y: np.ndarray
    ts: float
    t0: float = 0.0
    input_name: str = "u"
    output_name: str = "y"
    u_offset: float = 0.0
    y_offset: float = 0.0
    extra: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        u = _as_signal(self.u, f"the input '{self.input_name}'")
        y = _as_signal(self.y, f"the output '{self.output_name}'")
        if u.size != y.size:
            raise EhatrackError(f"input and output differ in length ({u.size} and {y.size} samples)")
        if not (np.isfinite(self.ts) and self.ts > 0):
            raise EhatrackError(f"the sample time must be a positive number of seconds, got {self.ts!r}")
        extra = {k: _as_signal(v, f"signal '{k}'") for k, v in dict(self.extra).items()}
        for k, v in extra.items():
            if v.size != u.size:
                raise EhatrackError(f"signal '{k}' has {v.size} samples, the data {u.size}")
        object.__setattr__(self, "u", u)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "ts", float(self.ts))
        object.__setattr__(self, "extra", extra)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.u.size)

    @property
    def time(self) -> np.ndarray:
        """Time stamps, s."""
        return self.t0 + self.ts * np.arange(self.n)

    def replace(self, **changes) -> IOData:
        """A copy with some fields changed."""
        fields: dict[str, Any] = dict(
            u=self.u,
            y=self.y,
            ts=self.ts,
            t0=self.t0,
            input_name=self.input_name,
            output_name=self.output_name,
            u_offset=self.u_offset,
            y_offset=self.y_offset,
            extra=self.extra,
        )
        fields.update(changes)
        return IOData(**fields)

    def __getitem__(self, sl: slice) -> IOData:
        if not isinstance(sl, slice) or (sl.step not in (None, 1)):
            raise EhatrackError("IOData can only be sliced with a contiguous slice")
        start = range(self.n)[sl].start if self.n else 0
        return self.replace(
            u=self.u[sl], y=self.y[sl], t0=self.t0 + start * self.ts, extra={k: v[sl] for k, v in self.extra.items()}
        )

    def __repr__(self) -> str:
        return f"IOData(n={self.n}, ts={self.ts:g} s, input='{self.input_name}', output='{self.output_name}')"


def from_arrays(u, y, ts: float | None = None, t=None, **kw) -> IOData:
    """Build :class:`IOData` from arrays, with a sample time or time stamps.

    Parameters
    ----------
    u, y : array_like
        Input and output samples (copied).
    ts : float, optional
        Sample time, s.  Required unless ``t`` is given.
    t : array_like, optional
        Time stamps, s; checked for uniform, increasing spacing.
    **kw
        Further :class:`IOData` fields (names, ``extra``).
    """
    if t is not None:
        ts_t = check_sample_time(t)
        if ts is not None and abs(ts - ts_t) > TIME_RTOL * ts:
            raise EhatrackError(f"the time stamps give a sample time of {ts_t:g} s, not {ts:g} s")
        kw.setdefault("t0", float(np.asarray(t, dtype=float)[0]))
        ts = ts_t
    if ts is None:
        raise EhatrackError("give the sample time ts or the time stamps t")
    return IOData(u, y, ts, **kw)


def _column(cols: dict, name: str, path) -> np.ndarray:
    if name not in cols:
        raise EhatrackError(f"{path}: no column '{name}' (columns: {', '.join(cols) or 'none'})")
    return cols[name]


def _build(cols: dict, path, input: str, output: str, time: str | None, ts: float | None, extra_names=()) -> IOData:
    u = _column(cols, input, path)
    y = _column(cols, output, path)
    t = cols.get(time) if time else None
    if time and t is None and ts is None:
        raise EhatrackError(
            f"{path}: no time column '{time}' (columns: {', '.join(cols)}); give the sample time instead"
        )
    extra = {k: cols[k] for k in extra_names if k in cols}
    try:
        return from_arrays(u, y, ts=ts if t is None else None, t=t, input_name=input, output_name=output, extra=extra)
    except EhatrackError as exc:
        raise EhatrackError(f"{path}: {exc}") from None


def _is_name(text: str) -> bool:
    """A column name: starts with a letter or _, printable, no '=' (which marks a key = value file)."""
    return (text[0].isalpha() or text[0] == "_") and text.isprintable() and "=" not in text


def _is_number(text: str, decimal: str = ".") -> bool:
    try:
        float(text.replace(decimal, ".") if decimal != "." else text)
    except ValueError:
        return False
    return True


def _skipped(row: list[str]) -> bool:
    """A blank line (or one of spaces) or a comment line: not data."""
    return not row or (len(row) == 1 and not row[0].strip()) or row[0].lstrip().startswith("#")


def _not_utf8(path: Path, exc: UnicodeDecodeError) -> EhatrackError:
    return EhatrackError(
        f"{path}: not a CSV data file (binary or not UTF-8 text at byte {exc.start}); for MATLAB data use a .mat file"
    )


def _read_rows(raw: bytes, path: Path, delimiter: str = ",", limit: int | None = None) -> list[list[str]]:
    """The rows of a CSV text file (comment lines dropped), at most MAX_SAMPLES + 1 of them (or ``limit``)."""
    rows: list[list[str]] = []
    try:
        text = raw.decode("utf-8-sig")  # a byte-order mark is not part of the header
        with io.StringIO(text, newline="") as fh:
            for row in csv.reader(fh, delimiter=delimiter):
                if _skipped(row):
                    continue
                if len(rows) > MAX_SAMPLES:
                    raise EhatrackError(f"{path}: more than {MAX_SAMPLES:.0e} samples; at most {MAX_SAMPLES:.0e}")
                rows.append(row)
                if limit is not None and len(rows) >= limit:
                    break
    except UnicodeDecodeError as exc:
        raise _not_utf8(path, exc) from None
    except csv.Error as exc:
        raise EhatrackError(f"{path}: not a CSV data file ({exc})") from None
    return rows


def _header(raw: bytes, path: Path, delimiter: str, decimal: str) -> tuple[list[str], int]:
    """The checked column names and the byte offset where the data rows start."""
    offset = 0
    try:
        while True:
            if offset >= len(raw):
                raise EhatrackError(f"{path}: the file is empty")
            end = raw.find(b"\n", offset)
            end = len(raw) if end < 0 else end + 1
            try:
                text = raw[offset:end].decode("utf-8-sig" if offset == 0 else "utf-8")
            except UnicodeDecodeError as exc:
                exc.start += offset  # where in the file, not in the line
                raise
            offset = end
            rows = list(csv.reader([text], delimiter=delimiter))
            if not _skipped(rows[0] if rows else []):
                break
    except UnicodeDecodeError as exc:
        raise _not_utf8(path, exc) from None
    except csv.Error as exc:  # e.g. a quoted header name spanning lines
        raise EhatrackError(f"{path}: not a CSV data file ({exc})") from None
    header = [h.strip() for h in rows[0]]
    if len(header) == 1:
        others = [sep for sep in (";", "\t", ",", " ") if sep != delimiter and sep in header[0]]
        if others and len(_read_rows(raw, path, delimiter, limit=2)) > 1:
            raise EhatrackError(
                f"{path}: the columns seem separated by {others[0]!r}, not by {delimiter!r}: give the delimiter "
                f"(delimiter={others[0]!r}, --delimiter {others[0]!r})"
            )
    if any(_is_number(h, decimal) for h in header) or not all(header):
        raise EhatrackError(f"{path}: the first row must name the columns (e.g. t,u,y)")
    if len(header) < 2 or not all(_is_name(h) for h in header):
        raise EhatrackError(
            f"{path}: does not look like a CSV data file: its first row should name at least two columns, "
            f"{'comma' if delimiter == ',' else repr(delimiter)}-separated, e.g. t,u,y"
        )
    if len(set(header)) != len(header):
        raise EhatrackError(f"{path}: repeated column names in the header {header}")
    return header, offset


def _fast_table(raw: bytes, header: list[str], offset: int, delimiter: str, decimal: str) -> np.ndarray | None:
    """The data rows by pandas' C parser, or None where it cannot read them as a full table of numbers.

    Strict on purpose (every cell a number, no missing cell, no comment rows): whatever it does not
    take, the row-by-row reader decides, with the line and column of what is wrong.
    """
    import pandas as pd

    if raw.count(b"\n") > MAX_SAMPLES + 1:  # perhaps too many rows: the row reader stops at the limit
        return None
    try:
        with io.BytesIO(raw) as fh, warnings.catch_warnings():
            # a row longer than the header is a warning to pandas (and its cells dropped): not here
            warnings.simplefilter("error", pd.errors.ParserWarning)
            fh.seek(offset)
            frame = pd.read_csv(
                fh,
                sep=delimiter,
                decimal=decimal,
                header=None,
                names=header,
                index_col=False,
                dtype=float,
                na_filter=False,
                engine="c",
                encoding="utf-8",
            )
    except (ValueError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.ParserWarning):
        return None
    data = frame.to_numpy(dtype=float)
    if data.shape[1] != len(header) or np.isnan(data).any():
        return None
    return data


def _slow_table(raw: bytes, path: Path, header: list[str], delimiter: str, decimal: str) -> np.ndarray:
    """The data rows read one by one: the reference for what a data file may hold, and its messages."""
    rows = _read_rows(raw, path, delimiter)
    data = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise EhatrackError(f"{path}: line {i + 2} has {len(row)} fields, the header {len(header)}")
        for j, cell in enumerate(row):
            try:
                data[i, j] = float(cell.replace(decimal, ".") if decimal != "." else cell)
            except ValueError:
                if not cell.strip():
                    raise EhatrackError(f"{path}: line {i + 2}, column '{header[j]}' is empty") from None
                # a quoted cell may hold line breaks or control characters: show them escaped, on one line
                text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in cell.strip())
                shown = text if len(text) <= 24 else text[:21] + "..."
                raise EhatrackError(f"{path}: line {i + 2}, column '{header[j]}': '{shown}' is not a number") from None
    return data


def _check_separators(delimiter: str, decimal: str) -> None:
    if not (isinstance(delimiter, str) and len(delimiter) == 1) or delimiter in '\r\n"#' or delimiter.isalnum():
        raise EhatrackError(f"the delimiter must be one character such as ',' ';' or a tab, got {delimiter!r}")
    if decimal not in (".", ","):
        raise EhatrackError(f"the decimal separator must be '.' or ',', got {decimal!r}")
    if decimal == delimiter:
        raise EhatrackError(f"the decimal separator {decimal!r} cannot also separate the columns: give delimiter=';'")


def load_csv(
    path,
    input: str = "u",
    output: str = "y",
    time: str | None = "t",
    ts: float | None = None,
    extra=("r",),
    delimiter: str = ",",
    decimal: str = ".",
    max_rows: int | None = None,
) -> IOData:
    """Read a CSV file with a header row of column names.

    Parameters
    ----------
    path : str or Path
        The file: UTF-8 text (a byte-order mark is allowed), first row the column names, every
        other row numbers; blank lines and lines starting with ``#`` are ignored.
    input, output : str, optional
        Names of the input and output columns (default ``u`` and ``y``).
    time : str or None, optional
        Name of the time column (s, default ``t``).  If the file has none,
        give ``ts``.
    ts : float, optional
        Sample time, s, used when there is no time column.
    extra : sequence of str, optional
        Further columns to keep if present (default the reference ``r``).
    delimiter : str, optional
        The column separator, one character (default ``,``; ``;`` or a tab as European lab
        software and spreadsheets write them).
    decimal : {".", ","}, optional
        The decimal separator (``,`` with ``delimiter=";"`` for files written with a decimal
        comma).
    max_rows : int, optional
        Read only the first ``max_rows`` data rows (a real-time log's samples before its final
        safe write, say).

    Raises
    ------
    EhatrackError
        If the file has no header, a missing column, a cell that is not a
        number, or bad time stamps.

    Notes
    -----
    pandas' C parser reads the rows (about 30 times faster than Python's ``csv`` module at
    400,000 rows); a file it does not read as a full table of numbers is read again row by row,
    which names the line and column of the first bad cell.
    """
    path = Path(path)
    _check_separators(delimiter, decimal)
    raw = read_bytes(path, "data", MAX_DATA_BYTES)  # one read of a regular file: every pass below reads these bytes
    header, offset = _header(raw, path, delimiter, decimal)
    data = _fast_table(raw, header, offset, delimiter, decimal)
    if data is None:
        data = _slow_table(raw, path, header, delimiter, decimal)
    if max_rows is not None:
        data = data[:max_rows]
    if data.shape[0] == 0:
        raise EhatrackError(f"{path}: a header but no data rows")
    cols = {h: data[:, j] for j, h in enumerate(header)}
    return _build(cols, path, input, output, time, ts, extra)


#: MATLAB iddata property names (as ``get(data)`` gives them) beside the short u, y.
_IDDATA_ALIASES = {"u": "InputData", "y": "OutputData"}


def _signals(items, path, where: str, ts: float | None) -> tuple[dict, float | None, list[str]]:
    """1-D numeric variables as signals, a scalar Ts/ts as the sample time, the rest described."""
    cols: dict[str, np.ndarray] = {}
    others: list[str] = []
    for k, v in items:
        arr = np.asarray(v)
        if arr.dtype.kind in "fiub" and arr.ndim == 2 and 1 in arr.shape:
            arr = arr.ravel()  # a MATLAB row or column vector
        if arr.dtype.kind in "fiub" and arr.ndim == 1 and arr.size > 1:
            if arr.size > MAX_SAMPLES:
                raise EhatrackError(f"{path}: variable {where}{k} has {arr.size} samples; at most {MAX_SAMPLES:.0e}")
            cols[k] = arr.astype(float)
        elif arr.dtype.kind in "fiub" and arr.size == 1 and k in ("Ts", "ts"):
            ts = float(arr.ravel()[0]) if ts is None else ts
        else:
            others.append(f"{where}{k} ({'x'.join(map(str, arr.shape)) or 'scalar'} {arr.dtype.kind})")
    return cols, ts, others


def _from_variables(raw: dict, path, input, output, time, ts, extra) -> IOData:
    """Signals from top-level vectors, or from the one struct that holds the input and output."""
    top = [(k, v) for k, v in raw.items() if not k.startswith("__") and not isinstance(v, dict)]
    cols, ts_top, others = _signals(top, path, "", ts)
    structs = {k: v for k, v in raw.items() if isinstance(v, dict)}
    if not (input in cols and output in cols) and structs:
        found = []
        for name, fields in structs.items():
            fields = dict(fields)
            for short, long in _IDDATA_ALIASES.items():  # iddata's InputData/OutputData as u/y
                if short not in fields and long in fields:
                    fields[short] = fields[long]
            s_cols, s_ts, _ = _signals(fields.items(), path, f"{name}.", ts)
            if input in s_cols and output in s_cols:
                found.append((name, s_cols, s_ts))
        if len(found) > 1:
            raise EhatrackError(
                f"{path}: several structs hold '{input}' and '{output}' ({', '.join(f[0] for f in found)}); "
                "save one per file"
            )
        if found:
            return _build(found[0][1], path, input, output, time, found[0][2], extra)
        others += [f"{k} (struct with fields {', '.join(list(v)[:6])})" for k, v in structs.items()]
    if not cols:
        held = f"; it holds {', '.join(others[:5])}" if others else ""
        raise EhatrackError(f"{path}: no signal vectors (1-D numeric variables) in the file{held}")
    return _build(cols, path, input, output, time, ts_top, extra)


def _hdf5_variables(raw: bytes, path: Path) -> dict:
    """The variables of a MATLAB v7.3 file (HDF5): numeric arrays, and structs as dicts of them."""
    h5py = require("h5py", "reading MATLAB v7.3 (HDF5) .mat files")
    try:
        fh = h5py.File(io.BytesIO(raw), "r")
    except OSError as exc:
        raise EhatrackError(f"{path}: not a readable MATLAB v7.3 file ({exc})") from None

    def value(node):
        if isinstance(node, h5py.Group):
            return {k: value(v) for k, v in node.items()} if node.attrs.get("MATLAB_class") == b"struct" else None
        if node.attrs.get("MATLAB_empty") or node.dtype.kind not in "fiub" or node.size > MAX_SAMPLES:
            return np.asarray(np.zeros((0,)) if node.size > MAX_SAMPLES else [], dtype=object)
        return node[()]

    with fh:
        out = {k: value(v) for k, v in fh.items() if not k.startswith("#")}
    return {k: v for k, v in out.items() if v is not None}


def load_mat(
    path, input: str = "u", output: str = "y", time: str | None = "t", ts: float | None = None, extra=("r",)
) -> IOData:
    """Read a MATLAB ``.mat`` file whose variables, or one struct's fields, are the signals.

    Parameters
    ----------
    path : str or Path
        A ``.mat`` file: v4 to v7.2 (read by :func:`scipy.io.loadmat`) or v7.3 (HDF5, read by
        h5py: ``pip install 'ehatrack[mat73]'``).  Signals are vector variables, one per signal;
        a scalar variable ``Ts`` or ``ts`` gives the sample time if there is no time vector.  Or
        one struct holds them as fields, laid out as MATLAB's ``iddata``: ``u`` and ``y`` (or
        ``InputData`` and ``OutputData``, as ``get(data)`` names them) and ``Ts``, e.g. saved by
        ``s = struct('u', data.u, 'y', data.y, 'Ts', data.Ts); save f.mat s``.
    input, output, time, ts, extra
        As for :func:`load_csv`.
    """
    from scipy.io import loadmat

    path = Path(path)
    raw_bytes = read_bytes(path, "data", MAX_DATA_BYTES)
    if not raw_bytes:
        raise EhatrackError(f"{path}: the file is empty")
    if raw_bytes[:8] == b"\x89HDF\r\n\x1a\n" or b"MATLAB 7.3" in raw_bytes[:128]:
        raw = _hdf5_variables(raw_bytes, path)
    else:
        try:
            raw = loadmat(io.BytesIO(raw_bytes), simplify_cells=True)
        except NotImplementedError as exc:
            raise EhatrackError(f"{path}: a MATLAB file this reader cannot open ({exc})") from None
        except Exception as exc:  # any failure to parse a foreign binary format means the same to the user
            raise EhatrackError(f"{path}: not a readable MATLAB .mat file ({type(exc).__name__}: {exc})") from None
    return _from_variables(raw, path, input, output, time, ts, extra)


def load_parquet(
    path, input: str = "u", output: str = "y", time: str | None = "t", ts: float | None = None, extra=("r",)
) -> IOData:
    """Read a Parquet file whose numeric columns are the signals (needs pyarrow: ``ehatrack[campaign]``).

    Parameters
    ----------
    path : str or Path
        The file.  A time column may be numeric (s) or a timestamp or duration type (converted to
        seconds from the first sample).
    input, output, time, ts, extra
        As for :func:`load_csv`.
    """
    pq = require("pyarrow.parquet", "reading Parquet data files")
    path = Path(path)
    raw = read_bytes(path, "data", MAX_DATA_BYTES)
    if not raw:
        raise EhatrackError(f"{path}: the file is empty")
    try:
        pfile = pq.ParquetFile(io.BytesIO(raw))
        if pfile.metadata.num_rows > MAX_SAMPLES:
            raise EhatrackError(f"{path}: {pfile.metadata.num_rows} rows; at most {MAX_SAMPLES:.0e} samples")
        frame = pfile.read().to_pandas()
    except EhatrackError:
        raise
    except Exception as exc:  # a foreign binary format: any failure means the same to the user
        raise EhatrackError(f"{path}: not a readable Parquet file ({type(exc).__name__}: {exc})") from None
    cols = {}
    for name in frame.columns:
        col = frame[name]
        if col.dtype.kind in "mM":  # timestamps and durations: seconds from the first sample
            col = (col - col.iloc[0]).dt.total_seconds()
        if col.dtype.kind in "fiub":
            cols[str(name)] = col.to_numpy(dtype=float)
    if not cols:
        raise EhatrackError(f"{path}: no numeric columns (it holds {', '.join(map(str, frame.columns[:5]))})")
    return _build(cols, path, input, output, time, ts, extra)


#: Loaders by file extension; anything else is read as CSV.
_LOADERS = {".mat": load_mat, ".parquet": load_parquet, ".pq": load_parquet}


def load_data(path, delimiter: str = ",", decimal: str = ".", **kw) -> IOData:
    """Read CSV, ``.mat`` or Parquet data, chosen by the file extension (see :func:`load_csv`).

    Parameters
    ----------
    path : str or Path
        The file: ``.mat`` (:func:`load_mat`), ``.parquet`` or ``.pq`` (:func:`load_parquet`),
        anything else CSV (:func:`load_csv`).
    delimiter, decimal : str, optional
        The CSV column and decimal separators (CSV files only).
    **kw
        ``input``, ``output``, ``time``, ``ts``, ``extra`` as for :func:`load_csv`.
    """
    path = regular_file(path, "data")
    loader = _LOADERS.get(path.suffix.lower())
    if loader is None:
        return load_csv(path, delimiter=delimiter, decimal=decimal, **kw)
    if (delimiter, decimal) != (",", "."):
        raise EhatrackError(f"{path}: the delimiter and decimal separator apply to CSV files only")
    return loader(path, **kw)


def detrend(data: IOData, kind: str = "constant") -> IOData:
    """Remove the operating point from input and output.

    Parameters
    ----------
    data : IOData
        The record (not modified).
    kind : {"constant", "linear", "none"}, optional
        ``constant`` removes the means (stored as ``u_offset`` / ``y_offset``
        so a model can be used about the operating point); ``linear`` removes
        a least-squares straight line from each signal (the offsets stored are
        the line's values at the first sample); ``none`` returns the data.
    """
    if kind == "none":
        return data
    if kind == "constant":
        mu, my = float(np.mean(data.u)), float(np.mean(data.y))
        return data.replace(u=data.u - mu, y=data.y - my, u_offset=data.u_offset + mu, y_offset=data.y_offset + my)
    if kind == "linear":
        k = np.arange(data.n, dtype=float)
        pu = np.polyfit(k, data.u, 1)
        py = np.polyfit(k, data.y, 1)
        return data.replace(
            u=data.u - np.polyval(pu, k),
            y=data.y - np.polyval(py, k),
            u_offset=data.u_offset + pu[1],
            y_offset=data.y_offset + py[1],
        )
    raise EhatrackError(f"unknown detrend kind '{kind}' (use constant, linear or none)")


def split(data: IOData, fraction: float = 0.7) -> tuple[IOData, IOData]:
    """Split into an estimation part (the first ``fraction``) and a validation part.

    Parameters
    ----------
    data : IOData
        The record (not modified).
    fraction : float, optional
        Share of samples for estimation, ``0 < fraction < 1``.
    """
    if not (0.0 < fraction < 1.0):
        raise EhatrackError(f"the estimation fraction must lie strictly between 0 and 1, got {fraction!r}")
    k = round(fraction * data.n)
    if k < 2 or data.n - k < 2:
        raise EhatrackError(f"{data.n} samples are too few to split at {fraction:g}")
    return data[:k], data[k:]
