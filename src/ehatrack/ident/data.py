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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ehatrack.errors import EhatrackError
from ehatrack.readfile import MAX_DATA_BYTES, open_text, read_bytes, regular_file
from ehatrack.schema import MAX_SAMPLES

__all__ = ["IOData", "from_arrays", "load_csv", "load_mat", "load_data", "detrend", "split", "check_sample_time"]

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


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _read_rows(path: Path) -> list[list[str]]:
    """The rows of a CSV text file (comment lines dropped), at most MAX_SAMPLES + 1 of them."""
    rows: list[list[str]] = []
    try:
        with open_text(path, "data", MAX_DATA_BYTES) as fh:  # a byte-order mark is not part of the header
            for row in csv.reader(fh):
                if not row or row[0].lstrip().startswith("#"):
                    continue
                if len(rows) > MAX_SAMPLES:
                    raise EhatrackError(f"{path}: more than {MAX_SAMPLES:.0e} samples; at most {MAX_SAMPLES:.0e}")
                rows.append(row)
    except UnicodeDecodeError as exc:
        raise EhatrackError(
            f"{path}: not a CSV data file (binary or not UTF-8 text at byte {exc.start}); "
            "for MATLAB data use a .mat file"
        ) from None
    except csv.Error as exc:
        raise EhatrackError(f"{path}: not a CSV data file ({exc})") from None
    return rows


def load_csv(
    path, input: str = "u", output: str = "y", time: str | None = "t", ts: float | None = None, extra=("r",)
) -> IOData:
    """Read a CSV file with a header row of column names.

    Parameters
    ----------
    path : str or Path
        The file.  Comma separated, first row holds the column names, every
        other row numbers; lines starting with ``#`` are ignored.
    input, output : str, optional
        Names of the input and output columns (default ``u`` and ``y``).
    time : str or None, optional
        Name of the time column (s, default ``t``).  If the file has none,
        give ``ts``.
    ts : float, optional
        Sample time, s, used when there is no time column.
    extra : sequence of str, optional
        Further columns to keep if present (default the reference ``r``).

    Raises
    ------
    EhatrackError
        If the file has no header, a missing column, a cell that is not a
        number, or bad time stamps.
    """
    path = Path(path)
    rows = _read_rows(path)
    if not rows:
        raise EhatrackError(f"{path}: the file is empty")
    header = [h.strip() for h in rows[0]]
    if len(header) == 1 and len(rows) > 1 and any(sep in header[0] for sep in (";", "\t", " ")):
        sep = next(s for s in (";", "\t", " ") if s in header[0])
        raise EhatrackError(
            f"{path}: the columns seem separated by {sep!r}, not by commas: save the data as comma-separated CSV"
        )
    if any(_is_number(h) for h in header) or not all(header):
        raise EhatrackError(f"{path}: the first row must name the columns (e.g. t,u,y)")
    if len(header) < 2 or not all(_is_name(h) for h in header):
        raise EhatrackError(
            f"{path}: does not look like a CSV data file: its first row should name at least two columns, "
            "comma-separated, e.g. t,u,y"
        )
    if len(set(header)) != len(header):
        raise EhatrackError(f"{path}: repeated column names in the header {header}")
    if len(rows) == 1:
        raise EhatrackError(f"{path}: a header but no data rows")
    data = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise EhatrackError(f"{path}: line {i + 2} has {len(row)} fields, the header {len(header)}")
        for j, cell in enumerate(row):
            try:
                data[i, j] = float(cell)
            except ValueError:
                if not cell.strip():
                    raise EhatrackError(f"{path}: line {i + 2}, column '{header[j]}' is empty") from None
                # a quoted cell may hold line breaks or control characters: show them escaped, on one line
                text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in cell.strip())
                shown = text if len(text) <= 24 else text[:21] + "..."
                raise EhatrackError(f"{path}: line {i + 2}, column '{header[j]}': '{shown}' is not a number") from None
    cols = {h: data[:, j] for j, h in enumerate(header)}
    return _build(cols, path, input, output, time, ts, extra)


def load_mat(
    path, input: str = "u", output: str = "y", time: str | None = "t", ts: float | None = None, extra=("r",)
) -> IOData:
    """Read a MATLAB ``.mat`` file whose variables are the signals.

    Parameters
    ----------
    path : str or Path
        A ``.mat`` file (v4–v7.2, as read by :func:`scipy.io.loadmat`) holding
        one vector variable per signal.  A scalar variable ``Ts`` or ``ts``
        gives the sample time if there is no time vector.
    input, output, time, ts, extra
        As for :func:`load_csv`.
    """
    from scipy.io import loadmat

    path = Path(path)
    raw_bytes = read_bytes(path, "data", MAX_DATA_BYTES)
    if not raw_bytes:
        raise EhatrackError(f"{path}: the file is empty")
    if raw_bytes[:8] == b"\x89HDF\r\n\x1a\n" or b"MATLAB 7.3" in raw_bytes[:128]:
        raise EhatrackError(f"{path}: a MATLAB v7.3 (HDF5) file: save it with save(..., '-v7') or export a CSV")
    try:
        raw = loadmat(io.BytesIO(raw_bytes), squeeze_me=True)
    except NotImplementedError as exc:
        raise EhatrackError(f"{path}: a MATLAB file this reader cannot open ({exc})") from None
    except Exception as exc:  # any failure to parse a foreign binary format means the same to the user
        raise EhatrackError(f"{path}: not a readable MATLAB .mat file ({type(exc).__name__}: {exc})") from None
    cols, others = {}, []
    for k, v in raw.items():
        if k.startswith("__"):
            continue
        arr = np.asarray(v)
        if arr.dtype.kind in "fiub" and arr.ndim == 1:
            if arr.size > MAX_SAMPLES:
                raise EhatrackError(f"{path}: variable {k} has {arr.size} samples; at most {MAX_SAMPLES:.0e}")
            cols[k] = arr.astype(float)
        elif arr.dtype.kind in "fiub" and arr.ndim == 0 and k in ("Ts", "ts") and ts is None:
            ts = float(arr)
        else:
            others.append(f"{k} ({'x'.join(map(str, arr.shape)) or 'scalar'} {arr.dtype.kind})")
    if not cols:
        held = f"; it holds {', '.join(others[:5])}" if others else ""
        raise EhatrackError(f"{path}: no signal vectors (1-D numeric variables) in the file{held}")
    return _build(cols, path, input, output, time, ts, extra)


def load_data(path, **kw) -> IOData:
    """Read CSV or ``.mat`` data, chosen by the file extension (see :func:`load_csv`)."""
    path = regular_file(path, "data")
    if path.suffix.lower() == ".mat":
        return load_mat(path, **kw)
    return load_csv(path, **kw)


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
