"""The HTML report of a real-time run, shared by ``ehatrack run`` (C loop) and ``ehatrack realtime`` (Python loop).

:func:`run_report` lays out one page with :class:`ehatrack.reporting.html.HtmlReport`:
what the run used (spec, I/O driver, period, scheduling and memory locking or
the fallback, duration), how it ended (faults: cause, sample, time, the safe
command written), tracking metrics (RMSE, maximum error, the steady-state error
of each set point: the mean error over the last second of its hold, DESIGN.md
§3), timing statistics per sample (wake-up lateness, compute and I/O time:
min / median / p99 / max in µs, and the overrun count), and the figures of
:mod:`ehatrack.realtime.figures`.  :func:`write_report` writes it as
``<stem>.html`` and ``<stem>.md`` atomically.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ehatrack.fileio import write_atomic
from ehatrack.realtime.figures import TIMING_SERIES
from ehatrack.realtime.report import loop_rows
from ehatrack.reporting.html import HtmlReport

__all__ = ["timing_statistics", "run_report", "write_report"]


def timing_statistics(log: Mapping[str, np.ndarray]) -> list[dict]:
    """Min, median, 99th percentile and max of each timing column of a log, µs.

    Parameters
    ----------
    log : mapping
        Log columns; the :data:`ehatrack.realtime.figures.TIMING_SERIES` ones
        present with finite values are summarised.  The compute time counts the
        samples where the controller ran (``fault`` 0): in the safe state it
        does not, and its zeros would read as a fast controller.

    Returns
    -------
    list of dict
        ``column``, ``label``, ``min``, ``median``, ``p99``, ``max`` (µs) and
        ``samples``, in :data:`TIMING_SERIES` order.
    """
    rows = []
    for col, label, _ in TIMING_SERIES:
        x = np.asarray(log.get(col, []), dtype=float)
        keep = np.isfinite(x)
        if x.size and "t" in log:
            keep &= loop_rows(log)  # the final safe write is not a sample
        if col == "compute_us" and "fault" in log:
            keep &= np.asarray(log["fault"]) == 0
        x = x[keep]
        if not x.size:
            continue
        rows.append(
            {
                "column": col,
                "label": label,
                "min": float(x.min()),
                "median": float(np.median(x)),
                "p99": float(np.percentile(x, 99)),
                "max": float(x.max()),
                "samples": int(x.size),
            }
        )
    return rows


def _us(x: float) -> str:
    return f"{x:.1f}" if x < 1000 else f"{x:.0f}"


def run_report(
    title: str,
    subtitle: str,
    settings: Mapping[str, object],
    log: Mapping[str, np.ndarray],
    ts: float,
    metrics: Mapping[str, Any],
    hold_windows: Sequence[Sequence[float]] = (),
    counts: Mapping[str, int] | None = None,
    faults: Sequence[Mapping] = (),
    safe_command: float | None = None,
    figures: Sequence[tuple[Path, str]] = (),
    warnings: Sequence[str] = (),
    notes: Sequence[str] = (),
    footer: str | None = None,
    fault_handling: bool = True,
    safe_confirmed: bool | None = None,
    safe_how: str = "",
) -> HtmlReport:
    """The report of one real-time run.

    Parameters
    ----------
    title, subtitle : str
        Page title and the line under it.
    settings : mapping
        What the run used, shown as the settings table (name -> value).
    log : mapping
        The run's log columns (``t``, ``r``, ``y`` and the timing columns, µs).
    ts : float
        Sample time, s (the overrun limit).
    metrics : mapping
        ``rmse`` and ``max_error`` (mm), ``sse`` (mm, one per hold window),
        optionally ``samples`` and ``window`` (s).
    hold_windows : sequence of (t0, t1)
        The windows of the steady-state errors, s.
    counts : mapping, optional
        Timing counters to list (``overruns``, ``lost``, ...).
    faults : sequence of mapping
        Latched faults (``cause``, ``sample``, ``time``, optional ``y``).
    safe_command : float, optional
        The valve command of the safe state, V.
    figures : sequence of (path, caption)
        PNGs to embed.
    warnings, notes : sequence of str
        Highlighted statements; small print.
    footer : str, optional
        Small print at the end (the ehatrack version).
    fault_handling : bool
        False for a loop without fail-safe behaviour (the Python loop): the
        faults section says so instead of "none".
    safe_confirmed : bool, optional
        Whether the plant side confirmed it holds the safe command (None: not
        known, the Python loop); ``safe_how`` says how (the end of "the safe
        command was ...": "acknowledged by the HIL server", "written to the
        DAQ card (... nothing reads the valve back)"), or why not.  An
        unconfirmed safe state is the report's first line.
    """
    if safe_confirmed is False:
        title = f"SAFE STATE NOT CONFIRMED: {title}"
    rep = HtmlReport(title, subtitle, footer)
    if safe_confirmed is False:
        rep.warning(
            f"The safe command ({safe_command:g} V) was written but **not confirmed**: {safe_how}. "
            "Check the valve before anything else."
        )
    if safe_confirmed is None:
        how = ""
    elif safe_confirmed:
        how = f", {safe_how}" if safe_how else ", confirmed"
    else:
        how = ", not confirmed"
    written = "set to" if safe_confirmed is None or safe_confirmed else "written as"
    for f in faults:
        rep.warning(
            f"The run ended on a **{f['cause']}** fault at sample {f['sample']} (t = {f['time']:.3f} s)"
            + (f": {f['origin']}" if f.get("origin") else "")
            + "; "
            + (f"the valve command was {written} the safe {safe_command:g} V{how}." if safe_command is not None else "")
        )
    for w in warnings:
        rep.warning(w)
    rep.settings(settings)

    rep.section("Faults")
    if faults:
        rows = [
            [
                f["cause"],
                f["sample"],
                f"{f['time']:.3f}",
                "" if f.get("y") is None else f"{f['y']:.4g}",
                "" if f.get("lateness_ms") is None else f"{f['lateness_ms']:.3g}",
                "" if safe_command is None else f"{safe_command:g}",
            ]
            for f in faults
        ]
        rep.table(
            ["cause", "sample", "time (s)", "y at the fault (mm)", "loop lateness (ms)", "safe command (V)"],
            rows,
            caption="Latched faults",
            id="fault-list",
        )
    elif fault_handling:
        rep.text(
            "No fault: the stroke guard, the measurement plausibility check and the communication watchdog "
            "stayed quiet"
            + (
                f"; the safe command ({safe_command:g} V) was written at the end{how}."
                if safe_command is not None
                else "."
            )
        )
    else:
        rep.text("This loop has no fault handling (no stroke guard, no watchdog, no safe state): on a rig use `run`.")

    rep.section("Tracking")
    rows = [["RMSE (mm)", metrics["rmse"]], ["max |r − y| (mm)", metrics["max_error"]]]
    if "samples" in metrics:
        rows.append(["samples", metrics["samples"]])
    window = metrics.get("window")
    if window:
        rows.append(["window (s)", f"{window[0]:.3f} – {window[1]:.3f}"])
    rep.table(["metric", "value"], rows, caption="Tracking of the measured position", id="tracking-metrics")
    sse = list(metrics.get("sse", []))
    if sse:
        t, r = np.asarray(log["t"]), np.asarray(log["r"])
        srows = []
        for i, ((t0, t1), e) in enumerate(zip(hold_windows, sse, strict=True)):
            sel = (t >= t0 - 1e-9) & (t < t1 - 1e-9)
            target = float(np.mean(r[sel])) if np.any(sel) else float("nan")
            srows.append([i + 1, target, f"{t0:g} – {t1:g}", e])
        rep.table(
            ["set point", "r (mm)", "window (s)", "steady-state error (mm)"],
            srows,
            caption="Steady-state error: mean of r − y over the last second of each hold",
            id="sse",
        )

    rep.section("Timing")
    stats = timing_statistics(log)
    rep.text(
        f"From the log, one value per sample; the period is {ts * 1e6:g} µs (a wake-up later than that is an "
        "overrun). Compute time counts the samples where the controller ran."
    )
    rep.table(
        ["µs per sample", "min", "median", "p99", "max", "samples"],
        [[s["label"], _us(s["min"]), _us(s["median"]), _us(s["p99"]), _us(s["max"]), s["samples"]] for s in stats],
        caption="Timing (µs)",
        id="timing-stats",
    )
    if counts:
        rep.table(["counter", "samples"], [[k, v] for k, v in counts.items()], caption="Counters", id="timing-counters")

    if figures:
        rep.section("Figures")
        for path, caption in figures:
            rep.figure(path, caption)
    if notes:
        rep.section("Notes")
        for n in notes:
            rep.note(n)
    return rep


def write_report(rep: HtmlReport, out, stem: str) -> tuple[Path, Path]:
    """Write ``rep`` as ``<stem>.html`` and ``<stem>.md`` in ``out``, each atomically."""
    out = Path(out)
    return write_atomic(out / f"{stem}.html", rep.to_html()), write_atomic(out / f"{stem}.md", rep.to_markdown())
