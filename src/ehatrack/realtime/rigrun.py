"""One run of a spec on a rig with the C loop: checks, safety settings, supervision, report.

:class:`RigRun` does everything that can fail on bad input before the first
sample (spec, reference, I/O address, rig file, the output folder), derives
the fail-safe settings (a spec without a stroke guard is given one from the
plant's stroke, and says so), starts the C loop on its own thread, and
afterwards reads the streamed log back and writes the report (JSON, figures
and an HTML page with its markdown) atomically, also for a run that ended on a
fault.

Before the first sample it measures the machine's timer wake-up latency for
about a second (:func:`~ehatrack.realtime.executor.probe_latency`, as
cyclictest does) and applies the profile: ``rig`` keeps the rig file's hard
deadlines and warns when the measured latency breaks them; ``desktop`` sizes
the read deadline, the stall limit and the watchdog from the measurement
(:func:`desktop_settings`, the C library's ``eha_rt_desktop_settings``, which
``eharun --profile desktop`` applies alike), for HIL simulation on an ordinary
PC, and says so in every output, naming each rig setting it loosened.

Exit codes (:attr:`RunResult.exit_code`): 0 the run ended without a fault;
3 it ended on a fault; 4 the safe command was not confirmed by the plant side
(whatever else happened: that comes first); 128 + signal number when stopped
by SIGINT / SIGTERM.
"""

from __future__ import annotations

import ctypes
import math
import os
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ehatrack import __version__
from ehatrack.errors import EhatrackError
from ehatrack.realtime import report
from ehatrack.realtime.executor import (
    CLoop,
    IoSpec,
    LatencyProbe,
    LoopStats,
    latency_check,
    probe_latency,
    safe_evidence,
)
from ehatrack.realtime.figures import write_run_figures
from ehatrack.realtime.html_report import run_report, write_report
from ehatrack.realtime.rig import RigConfig, valve_reach_mm_s
from ehatrack.spec.controller_spec import ControllerSpec

__all__ = [
    "RigRun",
    "RunResult",
    "EXIT_FAULT",
    "EXIT_UNCONFIRMED",
    "PROFILES",
    "desktop_settings",
    "LOG_NAME",
    "JSON_NAME",
    "FIGURE_NAME",
    "REPORT_STEM",
]

#: Exit code of a run that ended on a fault.
EXIT_FAULT = 3
#: Exit code of a run whose safe command the plant side did not confirm (it takes precedence).
EXIT_UNCONFIRMED = 4
#: ``--profile``: the rig file's hard deadlines, or deadlines sized from the measured latency.
PROFILES = ("rig", "desktop")
LOG_NAME, JSON_NAME, FIGURE_NAME = "rt_log.csv", "run.json", "run.png"
#: ``run.html`` / ``run.md`` (and the figures ``run.png``, ``run_timing.png``).
REPORT_STEM = "run"


@dataclass
class RunResult:
    """The outcome of a :class:`RigRun`.

    Attributes
    ----------
    doc : dict
        The run's JSON document (also in ``out/run.json``).
    exit_code : int
        0, 3 (fault) or 128 + signal.
    stats : LoopStats
        The C loop's measurements.
    log : dict
        The streamed log, read back (one array per column).
    """

    doc: dict
    exit_code: int
    stats: LoopStats
    log: dict


def desktop_settings(
    probe: LatencyProbe, ts: float, read_timeout: float, watchdog: int, stall_limit: float = 0.0
) -> dict:
    """Deadlines for HIL simulation on an ordinary PC, sized from its measured wake-up latency.

    The C library's rule (``eha_rt_desktop_settings``, ``eha/rt/config.h``), which
    ``eharun --profile desktop`` applies too: the stall limit (the loop's own
    lateness that is a fault) is 10 times the largest wake-up latency measured,
    within 0.1 to 1 s; the watchdog rides out as many samples of silence (the
    server runs on the same PC and stalls alike); the read is due three p99
    latencies plus 0.5 ms after its instant, within 0.6 and 0.8 periods (the
    server, on the normal scheduler of a busy PC, answers late more often than
    the probe's thread wakes late).  Never tighter than the rig settings given.

    Parameters
    ----------
    probe : LatencyProbe
        The measurement.
    ts : float
        Sample time, s.
    read_timeout : float
        The rig setting, s.
    watchdog : int
        The rig setting, samples.
    stall_limit : float
        The rig setting, s (0: the watchdog's ``watchdog + 1`` periods).

    Returns
    -------
    dict
        ``read_timeout`` (s), ``watchdog`` (samples), ``stall_limit`` (s).
    """
    from ehatrack.realtime import rtlib
    from ehatrack.runtime import cfields

    given = {"ts": ts, "read_timeout": read_timeout, "watchdog": int(watchdog), "stall_limit": stall_limit}
    cfg = cfields.fill(rtlib.rt_config_type(), rtlib.rt_config_fields(), given)
    rtlib.lib().eha_rt_desktop_settings(float(probe.p99_us), float(probe.max_us), ctypes.byref(cfg))
    return {"read_timeout": cfg.read_timeout, "watchdog": int(cfg.watchdog), "stall_limit": cfg.stall_limit}


def _stall_limit(ts: float, config: dict) -> float:
    """The stall limit ``config`` asks for, s (``eha_rt_stall_limit``: 0 is the watchdog's, at most 1 s)."""
    from ehatrack.realtime import rtlib
    from ehatrack.runtime import cfields

    keys = ("read_timeout", "watchdog", "stall_limit")
    cfg = cfields.fill(rtlib.rt_config_type(), rtlib.rt_config_fields(), {"ts": ts, **{k: config[k] for k in keys}})
    return float(rtlib.lib().eha_rt_stall_limit(ctypes.byref(cfg)))


def _check_out(out: Path) -> Path:
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise EhatrackError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None
    return out


class RigRun:
    """Prepare a real-time run of ``spec`` (every check happens here, before any sample).

    Parameters
    ----------
    spec : ControllerSpec
        The controller.
    io : IoSpec
        The I/O driver (:func:`ehatrack.realtime.executor.parse_io`).
    ref : array_like
        Reference, mm, one sample per ``spec.ts``.
    out : Path
        Folder for the log, the JSON and the figure (created; must be writable).
    rig : RigConfig, optional
        Rig settings (stroke, watchdog, safe command, ...).
    twin_params : ehatrack.twin.TwinParams, optional
        The twin of ``sim:twin`` (and the default stroke); the shipped one if None.
    seed : int
        Sensor-noise seed of an in-process plant.
    hold_windows : sequence of (t0, t1), optional
        The reference's steady-state windows, s (for the steady-state errors).
    settings : dict, optional
        More lines for the report's settings table (spec file, reference).
    profile : {"rig", "desktop"}
        Hard deadlines from the rig file, or sized from the measured latency.
    key : bytes, optional
        The HIL server's shared key (udp).
    probe_s : float
        How long to measure the wake-up latency before the run, s.
    """

    def __init__(
        self,
        spec: ControllerSpec,
        io: IoSpec,
        ref,
        out,
        rig: RigConfig | None = None,
        twin_params=None,
        seed: int = 1,
        hold_windows=(),
        settings: dict | None = None,
        profile: str = "rig",
        key: bytes = b"",
        probe_s: float = 1.0,
    ):
        from ehatrack import twin

        if profile not in PROFILES:
            raise EhatrackError(f"--profile must be one of {', '.join(PROFILES)}, got {profile!r}")
        if not (math.isfinite(probe_s) and 0.0 < probe_s <= 60.0):
            raise EhatrackError(f"the latency probe takes (0, 60] s, got {probe_s!r}")
        if key and io.kind != "udp":
            raise EhatrackError(f"--key is for a HIL server (udp:HOST:PORT), not --io {io}")
        self.profile, self.key, self.probe_s = profile, bytes(key), float(probe_s)
        self.probe: LatencyProbe | None = None
        self.profile_note = ""

        self.rig = rig or RigConfig()
        self.io = io
        self.notes: list[str] = []
        self.ref = np.array(ref, dtype=float).ravel()
        if self.ref.size == 0 or not np.all(np.isfinite(self.ref)):
            raise EhatrackError("the reference must be a non-empty array of finite positions (mm)")
        if seed < 0:
            raise EhatrackError("--seed must be a non-negative integer")
        self.out = _check_out(out)
        n_time = self.ref.size * spec.ts
        self.hold_windows = [(float(a), float(b)) for a, b in hold_windows if b <= n_time + 1e-9]
        self.settings = dict(settings or {})
        params = twin_params if twin_params is not None else twin.default_params()
        if io.kind == "sim" and abs(params.sample_time_s - spec.ts) > 1e-12 and io.plant == "twin":
            raise EhatrackError(f"the twin samples at {params.sample_time_s} s, the controller at {spec.ts} s")

        # --- the plant's stroke and the stroke guard ---------------------------------
        if self.rig.stroke_mm is not None:
            stroke, source = float(self.rig.stroke_mm), "the rig file"
        elif io.kind == "comedi":
            raise EhatrackError("a run on a DAQ needs the rig's stroke: give --rig with [plant] stroke_mm")
        elif io.kind == "sim" and io.plant == "linear":
            stroke, source = float(params.stroke_mm), "the twin parameters (the bench eq. (10) models)"
        else:
            stroke, source = float(params.stroke_mm), "the twin parameters"
        lim = spec.limits
        if lim.y_min is None and lim.y_max is None:
            margin = self.rig.stroke_margin_mm
            lo, hi = margin, stroke - margin
            if not lo < hi:
                raise EhatrackError(f"the stroke margin {margin} mm leaves no stroke of {stroke} mm")
            spec = spec.with_limits(replace(lim, y_min=lo, y_max=hi))
            guard_source = f"stroke {stroke:g} mm from {source}, margin {margin:g} mm"
            self.notes.append(f"the spec has no stroke guard: using [{lo:g}, {hi:g}] mm ({guard_source})")
        else:
            lo = -math.inf if lim.y_min is None else lim.y_min
            hi = math.inf if lim.y_max is None else lim.y_max
            guard_source = "the spec's limits"
        if self.ref.min() < lo or self.ref.max() > hi:
            raise EhatrackError(
                f"the reference spans [{self.ref.min():g}, {self.ref.max():g}] mm, "
                f"outside the stroke guard [{lo:g}, {hi:g}] mm"
            )
        self.spec = spec
        self.guard = (lo, hi)
        self.stroke, self.stroke_source = stroke, source

        # --- the loop's own settings -----------------------------------------------
        rate = self.rig.rate_max_mm_s
        if rate is None:
            rate = 1.5 * valve_reach_mm_s(params)
        self.rate_max = float(rate)
        read_timeout = self.rig.read_timeout_ms * 1e-3
        if not read_timeout < spec.ts:
            raise EhatrackError(
                f"rig: watchdog read_timeout_ms ({self.rig.read_timeout_ms:g}) must be below the sample time "
                f"({spec.ts * 1e3:g} ms)"
            )
        u_safe = lim.u_fault if self.rig.safe_command_v is None else self.rig.safe_command_v
        if not lim.u_min <= u_safe <= lim.u_max:
            raise EhatrackError(f"rig: the safe command {u_safe:g} V is outside the command range")
        self.u_safe = float(u_safe)
        rm = self.rig.range_margin_mm
        self.config = dict(
            read_timeout=read_timeout,
            watchdog=int(self.rig.watchdog_samples),
            y_lo=-rm,
            y_hi=stroke + rm,
            rate_max=self.rate_max,
            u_safe=self.u_safe,
            safe_ramp=float(self.rig.safe_ramp_v_s),
            safe_ramp_time=float(self.rig.safe_ramp_time_s),
            # a real plant's valve holds the last command while the loop stalls; the in-process
            # plant waits for the loop (its driver is paced: the C loop checks no stall there)
            stall_limit=self.rig.stall_ms * 1e-3,  # 0: the watchdog's, made explicit below
            priority=int(self.rig.priority),
            lock_memory=int(self.rig.lock_memory),
            start_tolerance=float(self.rig.start_tolerance_mm),
            frozen_time=float(self.rig.frozen_time_s),
            frozen_tol=float(self.rig.frozen_tol_mm),
            frozen_u=float(self.rig.frozen_command_v),
            null_band=float(self.rig.safe_null_band_v),
            safe_open=int(self.rig.safe_allow_outside_null_band),
        )
        self._check_config(spec.ts)
        self.config["stall_limit"] = _stall_limit(spec.ts, self.config)
        inject = None
        if self.rig.inject_freeze_at_s >= 0 or self.rig.inject_glitch_at_s >= 0:
            at = [
                round(s / spec.ts) if s >= 0 else -1 for s in (self.rig.inject_freeze_at_s, self.rig.inject_glitch_at_s)
            ]
            inject = (at[0], at[1], self.rig.inject_glitch_mm)
            self.notes.append("fault injection is on (rig [inject]): this run tests the safety chain")

        plant = None
        if io.kind == "sim":
            from ehatrack.experiment.plant_config import PlantConfig, build_plant

            if io.plant == "twin":
                plant = twin.TwinPlant(params, seed=seed)
            else:
                plant = build_plant(PlantConfig(kind="linear", seed=seed))
        self.log_path = self.out / LOG_NAME
        self._plant, self._inject = plant, inject
        self.loop: CLoop | None = None
        self._io_error = ""
        self.signal_name: str | None = None
        self.signal_number: int | None = None
        self._stop_early = self._estop_early = False

    def _check_config(self, ts: float) -> None:
        """The C loop's own check of its settings (every range and rule), named as in the rig file."""
        from ehatrack.realtime import rtlib
        from ehatrack.realtime.rig import rig_key

        def name(c_name: str) -> str:
            if c_name == "u_safe" and self.rig.safe_command_v is None:
                return "the safe command (the spec's limits.u_fault; the rig's [safe] command_v overrides it)"
            return rig_key(c_name)

        try:
            rtlib.rt_config({"ts": ts, **self.config}, name)
        except EhatrackError as exc:
            raise EhatrackError(f"rig: {exc}") from None
        if abs(self.u_safe) > self.config["null_band"]:
            self.notes.append(
                f"warning: the safe command {self.u_safe:g} V is outside the valve's null band "
                f"+-{self.config['null_band']:g} V ([safe] allow_outside_null_band = true): "
                "every way out leaves the valve open"
            )

    # --- the machine ------------------------------------------------------------
    def measure(self) -> LatencyProbe:
        """Measure the wake-up latency (once) and apply the profile to the loop's settings."""
        if self.probe is not None:
            return self.probe
        probe = probe_latency(self.probe_s, 0.001, int(self.rig.priority))
        self.probe = probe
        cfg, ts = self.config, self.spec.ts
        measured = (
            f"the machine's wake-up latency measured for {probe.seconds:g} s: p50 {probe.p50_us:.0f} µs, "
            f"p99 {probe.p99_us:.0f} µs, max {probe.max_us / 1e3:.2f} ms"
        )
        if self.profile == "desktop":
            given = {k: cfg[k] for k in ("read_timeout", "watchdog", "stall_limit")}
            cfg.update(desktop_settings(probe, ts, given["read_timeout"], int(given["watchdog"]), given["stall_limit"]))
            self._check_config(ts)

            def was(key, fmt):  # the rig setting it loosened, said beside the new one
                return f" (the rig's {fmt(given[key])})" if cfg[key] != given[key] else ""

            stall_none = " (none: the in-process plant waits for the loop)" if self.io.kind == "sim" else ""
            self.profile_note = (
                f"desktop profile, for HIL simulation on an ordinary PC (not for a rig): {measured}; read due "
                f"{cfg['read_timeout'] * 1e3:.2f} ms after each instant"
                f"{was('read_timeout', lambda v: f'{v * 1e3:g} ms')}, "
                f"a stall of the loop beyond {cfg['stall_limit'] * 1e3:.0f} ms"
                f"{was('stall_limit', lambda v: f'{v * 1e3:.0f} ms')}{stall_none} and {cfg['watchdog']} samples of "
                f"silence{was('watchdog', lambda v: f'{v}')} are faults"
            )
            self.notes.append(self.profile_note)
        else:
            self.profile_note = f"rig profile (the rig file's hard deadlines): {measured}"
            stall = cfg["stall_limit"]
            broken = []
            if self.io.kind != "sim" and probe.max_us * 1e-6 > stall:
                broken.append(
                    f"the stall limit of {stall * 1e3:.0f} ms (watchdog {cfg['watchdog']} samples of {ts * 1e3:g} ms)"
                )
            if self.io.kind != "sim" and probe.p99_us * 1e-6 > cfg["read_timeout"]:
                broken.append(f"the read deadline of {cfg['read_timeout'] * 1e3:g} ms")
            if broken:
                self.notes.append(
                    f"warning: {measured}: beyond {' and '.join(broken)}; expect a stall or watchdog fault on this "
                    "machine. For HIL simulation on a PC use --profile desktop"
                )
        return probe

    # --- supervision ------------------------------------------------------------
    def request_stop(self, signum: int | None = None, name: str | None = None) -> None:
        """Stop the run in its safe state (from a signal handler too)."""
        if signum is not None and self.signal_number is None:
            self.signal_number, self.signal_name = int(signum), name
        if self.loop is not None:
            self.loop.request_stop()
        else:
            self._stop_early = True

    def estop(self) -> None:
        """Latch an e-stop fault: the run ends in its safe state with exit code 3."""
        if self.loop is not None:
            self.loop.estop()
        else:
            self._estop_early = True

    def run(self, progress=None, every: float = 0.25) -> RunResult:
        """Run to the end, a fault or a stop; then read the log back and write the report.

        Parameters
        ----------
        progress : callable, optional
            Called with the samples done and the overruns so far, about every
            ``every`` seconds.
        every : float
            Seconds between progress calls.
        """
        self.measure()
        t_start = time.time()
        self.loop = CLoop(
            self.spec,
            self.io,
            self.ref,
            self.config,
            self.log_path,
            plant=self._plant,
            comedi=self.rig.comedi,
            inject=self._inject,
            key=self.key,
        )
        if self._estop_early:
            self.loop.estop()
        if self._stop_early:
            self.loop.request_stop()
        self.loop.start()
        while not self.loop.join(timeout=every):
            if progress:
                progress(self.loop.progress(), self.loop.overruns())
        if progress:  # the last word, before the report is drawn
            progress(self.loop.progress(), self.loop.overruns())
        stats = self.loop.stats()
        if stats.stop == "open":
            raise EhatrackError(f"--io {self.io}: {stats.io_error or 'the driver did not open'}")
        log = report.read_log(self.log_path)
        return self._report(stats, log, t_start)

    def _origin(self, fault: dict) -> str:
        """Whose failure a fault was: the loop's own process, the link, the plant or the controller."""
        late, missed, cfg = fault["lateness_ms"], fault["missed"], self.config
        if fault["cause"] == "stall":
            return (
                f"the loop's own process stalled: it woke {late:.1f} ms late, beyond its "
                f"{cfg['stall_limit'] * 1e3:.0f} ms stall limit (the link was not at fault)"
            )
        if fault["cause"] == "watchdog":
            return (
                f"the link went silent: {missed} reading{'s' if missed != 1 else ''} in a row lost or stale while "
                f"the loop itself was {late:.1f} ms late (watchdog {cfg['watchdog']} samples)"
            )
        if fault["cause"] == "io" and self._io_error:
            return f"the I/O driver failed: {self._io_error}"
        return ""

    def _report(self, stats: LoopStats, log: dict, t_start: float) -> RunResult:
        spec = self.spec
        self._io_error = stats.io_error
        faults = [stats.fault] if stats.fault else []
        for f in faults:
            f["origin"] = self._origin(f)
        if not stats.safe_confirmed:
            code = EXIT_UNCONFIRMED
        elif stats.fault:
            code = EXIT_FAULT
        elif stats.stop == "request":
            code = 128 + (self.signal_number or 2)
        else:
            code = 0
        notes = list(self.notes)
        if stats.sched_note:
            notes.append(f"scheduling: {stats.sched_note}")
        if stats.log_dropped:
            notes.append(f"{stats.log_dropped} log records were lost to a full ring")
        doc: dict = {
            "ehatrack_version": __version__,
            "controller": spec.name,
            "io": str(self.io),
            "ts": spec.ts,
            "samples": int(self.ref.size),
            "samples_run": stats.samples,
            "started": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(t_start)),
            "stop": stats.stop,
            "signal": self.signal_name,
            "exit_code": code,
            "timing": stats.timing(),
            "faults": faults,
            "metrics": report.run_metrics(log, int(self.ref.size), self.hold_windows),
            "safe_command": self.u_safe,
            "safe_command_confirmed": stats.safe_confirmed,
            "safe_confirmation": {
                "status": stats.safe_status,
                "ms": stats.safe_ms,
                "confirmed_by": stats.confirmed_by,  # server ack | server watchdog | driver write | ...
                "evidence": safe_evidence(stats.confirmed_by) if stats.safe_confirmed else "",
                "error": stats.safe_error,
            },
            "profile": self.profile,
            "profile_note": self.profile_note,
            "latency_probe": self.probe.to_dict() if self.probe else None,
            "latency_check": latency_check(self.probe, stats.lateness_p99_us) if stats.samples else None,
            "safety": {
                "stroke_mm": self.stroke,
                "stroke_source": self.stroke_source,
                "stroke_guard": list(self.guard),
                "plausible_range": [self.config["y_lo"], self.config["y_hi"]],
                "rate_max_mm_s": self.rate_max,
                "watchdog_samples": self.config["watchdog"],
                "read_timeout_ms": self.config["read_timeout"] * 1e3,
                "safe_ramp_v_s": self.config["safe_ramp"],
                "safe_ramp_time_s": self.config["safe_ramp_time"],
                "safe_ramp": {"samples": stats.ramp_samples, "ended": stats.ramp_end},
                "stall_limit_ms": self.config["stall_limit"] * 1e3,
                "stall_checked": not self.loop.paced if self.loop else self.io.kind != "sim",
                "frozen": {
                    "time_s": self.config["frozen_time"],
                    "tol_mm": self.config["frozen_tol"],
                    "command_v": self.config["frozen_u"],
                },
            },
            "log": str(self.log_path),
            "log_dropped": stats.log_dropped,
            "io_error": stats.io_error,
            "report": {"json": str(self.out / JSON_NAME), "figure": str(self.out / FIGURE_NAME)},
            "notes": notes,
        }
        title = f"{spec.name} on {self.io}{' [desktop profile]' if self.profile == 'desktop' else ''}, " + (
            f"fault {stats.fault['cause']} at {stats.fault['time']:.3f} s"
            if stats.fault
            else f"{stats.samples} samples, "
            + ("completed" if stats.stop == "end" else f"stopped by {self.signal_name or 'request'}")
        )
        figures = write_run_figures(self.out, REPORT_STEM, log, title, spec.ts, stats.fault, int(self.ref.size))
        html_path = self.out / f"{REPORT_STEM}.html"
        doc["report"].update(html=str(html_path), timing_figure=str(figures[1]))
        doc["metrics"]["sse_windows"] = [list(w) for w in self.hold_windows]
        report.write_json(self.out / JSON_NAME, doc)
        write_report(self._html(doc, stats, log, figures, title), self.out, REPORT_STEM)
        return RunResult(doc, code, stats, log)

    def _html(self, doc: dict, stats: LoopStats, log: dict, figures: list, title: str):
        """The run's HTML page (settings, faults, tracking, timing, figures)."""
        spec, cfg, ts = self.spec, self.config, self.spec.ts
        n = int(self.ref.size)
        ended = {
            "end": "the end of the reference",
            "fault": "a fault",
            "request": f"a stop request ({doc['signal'] or 'request'})",
        }.get(stats.stop, stats.stop)
        if stats.sched_fifo:
            sched = f"SCHED_FIFO, priority {cfg['priority']}"
        elif cfg["priority"] > 0:
            sched = "normal (SCHED_FIFO refused)"
        else:
            sched = "normal (SCHED_FIFO not asked for: priority 0)"
        memory = (
            "locked (mlockall)"
            if stats.memory_locked
            else ("not locked (refused)" if cfg["lock_memory"] else "not locked")
        )
        ramp = f", ramped at {cfg['safe_ramp']:g} V/s" if cfg["safe_ramp"] > 0 else ", stepped"
        settings = {
            "controller": spec.name,
            **self.settings,
            "I/O driver": f"`{self.io}`",
            "period": f"{ts * 1e3:g} ms",
            "duration": f"{stats.samples * ts:.3f} s run of {n * ts:g} s ({stats.samples} of {n} samples)",
            "ended by": ended,
            "scheduling": sched,
            "memory": memory,
            "stroke guard": f"[{self.guard[0]:g}, {self.guard[1]:g}] mm "
            f"({self.stroke:g} mm stroke from {self.stroke_source})",
            "plausible position": f"[{cfg['y_lo']:g}, {cfg['y_hi']:g}] mm, at most {self.rate_max:.0f} mm/s",
            "watchdog": f"{cfg['watchdog']} lost or late samples (read timeout {cfg['read_timeout'] * 1e3:g} ms)",
            "safe command": f"{self.u_safe:g} V{ramp} (within {cfg['safe_ramp_time']:g} s)",
            "safe command confirmed": (
                ("not read back" if stats.confirmed_by == "driver write" else "yes")
                + f": {doc['safe_confirmation']['evidence']} ({stats.safe_status}, in {stats.safe_ms:.2f} ms)"
                if stats.safe_confirmed
                else f"**no** ({stats.safe_status})"
            ),
            "stall limit": f"{cfg['stall_limit'] * 1e3:.0f} ms of the loop's own lateness"
            + (" (off: the in-process plant waits for the loop)" if self.io.kind == "sim" else ""),
            "profile": self.profile_note or self.profile,
            "started": doc["started"],
            "log": f"`{self.log_path.name}`",
        }
        warnings = []
        if stats.sched_note:
            warnings.append(
                f"Not real-time scheduled: {stats.sched_note}. Timing is what the normal scheduler gave; "
                "run as root or grant CAP_SYS_NICE and an rtprio/memlock limit for SCHED_FIFO and mlockall."
            )
        if self.profile == "desktop":
            warnings.append(f"Desktop profile: {self.profile_note}.")
        if stats.stop == "request":
            warnings.append(
                f"Stopped by {doc['signal'] or 'a request'} after {stats.samples} of {n} samples; "
                f"the safe command ({self.u_safe:g} V) was "
                + (doc["safe_confirmation"]["evidence"] if stats.safe_confirmed else "written, not confirmed")
                + "."
            )
        if stats.ramp_end not in ("", "at its rate") and stats.ramp_samples:
            warnings.append(f"The safe ramp ({stats.ramp_samples} samples) was {stats.ramp_end}.")
        if stats.overruns:
            warnings.append(f"{stats.overruns} sample(s) started more than one period ({ts * 1e3:g} ms) late.")
        if stats.log_dropped:
            warnings.append(f"{stats.log_dropped} log records were lost to a full ring: the log has gaps.")
        if stats.io_error:
            warnings.append(f"The I/O driver reported: {stats.io_error}")
        if stats.safe_error:
            warnings.append(f"The safe command was not confirmed: {stats.safe_error}")
        if stats.confirmed_by == "driver write":
            warnings.append(
                f"The safe command ({self.u_safe:g} V) was {doc['safe_confirmation']['evidence']}: "
                "the card took it, nobody confirmed the valve's position."
            )
        check = doc["latency_check"]
        if check and check["exceeded"]:
            warnings.append(f"Timing: {check['note']}.")
        counts = {
            "overruns (started over one period late)": stats.overruns,
            "readings lost or late": stats.lost,
            "readings not newer than the last (stale)": stats.stale,
            "readings skipped (the loop woke after their deadline)": stats.skipped,
            "samples run on the observer's prediction": stats.predicted,
            "log records lost": stats.log_dropped,
        }
        rep = run_report(
            f"Real-time run: {spec.name} on {self.io}" + (" [desktop profile]" if self.profile == "desktop" else ""),
            f"the C real-time loop (`ehatrack run`), {title.split(', ', 1)[1]}",
            settings,
            log,
            ts,
            doc["metrics"],
            self.hold_windows,
            counts,
            doc["faults"],
            self.u_safe,
            [
                (figures[0], "Tracking: reference and measured position, tracking error, valve command."),
                (figures[1], "Loop timing per sample (µs) and its distribution; the dashed line is one period."),
            ],
            warnings,
            doc["notes"],
            f"ehatrack {__version__}; log `{self.log_path.name}`, JSON `{JSON_NAME}`",
            safe_confirmed=stats.safe_confirmed,
            safe_how=doc["safe_confirmation"]["evidence"]
            if stats.safe_confirmed
            else stats.safe_error or stats.safe_status,
        )
        return rep
