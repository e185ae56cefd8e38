"""``ehatrack hil`` (the HIL plant server on UDP) and ``ehatrack realtime`` (the Python loop, for prototyping)."""

from __future__ import annotations

import sys
from pathlib import Path

from ehatrack.cli.common import dumps, duration, parse_host_port, parse_port, seed


def register(sub) -> None:
    h = sub.add_parser(
        "hil",
        help="serve the twin (or eq. 10) as a free-running hardware-in-the-loop plant on UDP",
        description="Serve a plant on UDP (HIL protocol v3) for `ehatrack run --io udp:HOST:PORT` and "
        "`ehatrack realtime --hil`.  Free-running: the twin runs on its own real-time clock in 1 ms "
        "sub-steps and holds the last command it received; --lockstep steps it once per command "
        "instead (bit-exact with the batch runner).  Like a valve amplifier it has its own watchdog: an "
        "owner silent for --owner-timeout, or one that closes, gets the valve set to --safe-command (logged "
        "and counted).  A session belongs to the holder of its random token; with --key every datagram "
        "is authenticated.  It measures the machine's wake-up latency for a second at start.  "
        "Ctrl-C or SIGTERM stops.",
    )
    h.add_argument("--plant", choices=("twin", "linear"), default="twin", help="plant to serve (default twin)")
    h.add_argument("--host", default="127.0.0.1", help="address to bind (default loopback)")
    h.add_argument("--port", type=int, default=5555, help="UDP port (0 picks a free one)")
    h.add_argument("--lockstep", action="store_true", help="one plant sample per command, not the clock")
    h.add_argument("--substep-ms", type=float, default=1.0, help="free-running twin step, ms (default 1)")
    h.add_argument("--priority", type=int, default=0, help="SCHED_FIFO priority where permitted (default 0: off)")
    h.add_argument("--seed", type=int, default=1, help="sensor-noise seed")
    h.add_argument("--twin-params", type=Path, help="twin parameter file")
    h.add_argument("--duration", type=float, help="stop after this many seconds (default: until stopped)")
    h.add_argument(
        "--owner-timeout", type=float, default=2.0, help="s of silence after which the owner's valve is nulled (2)"
    )
    h.add_argument("--safe-command", type=float, default=0.0, help="V the valve gets when a session ends (0)")
    h.add_argument("--key", type=Path, metavar="FILE", help="shared key: every datagram must carry its HMAC")
    h.set_defaults(func=run_hil)

    r = sub.add_parser(
        "realtime",
        help="prototype: a spec's C controller stepped from a Python loop (on a rig use `run`)",
        description="Step a ControllerSpec once per sample from a Python loop on the wall clock against a "
        "plant server (--hil HOST:PORT) or an in-process plant (--local), over "
        "the paper's trajectory or a config's; report timing and tracking (progress on stderr unless --json "
        "or --quiet).  For prototyping a "
        "new I/O in Python: it has none of the C loop's fail-safe behaviour (use `ehatrack run`).",
    )
    r.add_argument("spec", type=Path, help="controller spec (.toml/.json) from `ehatrack design`")
    where = r.add_mutually_exclusive_group(required=True)
    where.add_argument("--hil", metavar="HOST:PORT", help="plant server address")
    where.add_argument("--local", choices=("twin", "linear"), help="in-process plant")
    r.add_argument("--duration", type=float, help="seconds to run (default: the whole trajectory)")
    r.add_argument("--config", type=Path, help="experiment TOML (its [trajectory] is used)")
    r.add_argument("--no-pace", action="store_true", help="do not wait for the clock (as fast as possible)")
    r.add_argument("--seed", type=int, default=1, help="sensor-noise seed of a --local plant")
    r.add_argument(
        "--out",
        type=Path,
        help="folder for realtime_log.csv and the report (realtime.html, .md, realtime.png, realtime_timing.png)",
    )
    r.add_argument("--json", action="store_true", help="print timing and metrics as JSON (and no progress)")
    r.add_argument("--quiet", action="store_true", help="no progress bar or lines")
    r.set_defaults(func=run_realtime_cmd)


def run_hil(args) -> int:
    import math
    import signal
    import time

    from ehatrack.errors import EhatrackError
    from ehatrack.experiment.plant_config import PlantConfig, build_plant
    from ehatrack.realtime.hil import PlantServer

    seed(args.seed)
    if not args.host.strip():
        raise EhatrackError("--host is empty: give the address to serve on (127.0.0.1 for this machine only)")
    port = parse_port(args.port, "--port", allow_zero=True)
    if not (math.isfinite(args.substep_ms) and args.substep_ms > 0):
        raise EhatrackError("--substep-ms must be a positive number")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise EhatrackError("--duration must be a positive number of seconds")
    if not 0 <= args.priority <= 99:
        raise EhatrackError("--priority must be in 0..99")
    if not (math.isfinite(args.owner_timeout) and 0 < args.owner_timeout <= 3600):
        raise EhatrackError("--owner-timeout must be a number of seconds in (0, 3600]")
    if not (math.isfinite(args.safe_command) and -10.0 <= args.safe_command <= 10.0):
        raise EhatrackError("--safe-command must be a valve command in [-10, 10] V")
    from ehatrack.realtime.executor import probe_latency
    from ehatrack.realtime.key import is_loopback, load_key

    key = (
        load_key(args.key, warn=lambda msg: print(f"ehatrack hil: warning: {msg}", file=sys.stderr))
        if args.key
        else b""
    )
    cfg = PlantConfig(kind=args.plant, seed=args.seed, twin_params=str(args.twin_params) if args.twin_params else None)
    server = PlantServer(
        build_plant(cfg), args.host, port, lockstep=args.lockstep, substep=args.substep_ms * 1e-3,
        priority=args.priority, owner_timeout=args.owner_timeout, safe_command=args.safe_command, key=key,
    )  # fmt: skip
    mode = "lock-step" if args.lockstep else f"free-running, {server.substep * 1e3:g} ms sub-steps"
    if not key and not is_loopback(args.host):
        print(
            f"ehatrack hil: warning: serving on {args.host}, beyond this machine, without --key: anyone who can read "
            "the traffic can take a session (give the server and `ehatrack run` the same --key FILE)",
            file=sys.stderr,
        )
    probe = probe_latency(1.0, 0.001, args.priority)
    print(
        f"ehatrack hil: this machine's wake-up latency over {probe.seconds:g} s: p50 {probe.p50_us:.0f} us, "
        f"p99 {probe.p99_us:.0f} us, max {probe.max_us / 1e3:.2f} ms (the plant's sub-steps are late by as much)",
        file=sys.stderr,
    )
    print(
        f"serving the {args.plant} plant ({mode}) on udp://{server.host}:{server.port}"
        f"{' (authenticated)' if key else ''}; a session silent for {args.owner_timeout:g} s gets "
        f"{args.safe_command:g} V (Ctrl-C stops)",
        file=sys.stderr,
        flush=True,
    )
    # SIGTERM (and SIGINT where a background shell ignores it) end the server cleanly
    signal.signal(signal.SIGTERM, lambda *_: server.request_stop())
    signal.signal(signal.SIGINT, lambda *_: server.request_stop())
    server.start()
    t_end = None if args.duration is None else time.monotonic() + args.duration
    timeouts = 0
    try:
        while not server.wait(0.2):
            if t_end is not None and time.monotonic() >= t_end:
                server.request_stop()
            s = server.stats
            if s["owner_timeouts"] != timeouts:  # the amplifier's watchdog tripped: say so at once
                timeouts = s["owner_timeouts"]
                print(
                    f"ehatrack hil: the session's owner was silent for {args.owner_timeout:g} s (plant time "
                    f"{s['last_timeout_s']:.3f} s): valve set to the safe command {args.safe_command:g} V, session "
                    f"ended ({timeouts} so far)",
                    file=sys.stderr,
                    flush=True,
                )
    finally:
        server.stop()
    s = server.stats
    print(
        f"served {s['sessions']} session(s), {s['samples']} samples; {s['requests']} datagrams, "
        f"{s['malformed']} malformed, {s['refused']} refused, {s['duplicates']} duplicate or stale commands dropped, "
        f"{s['forged']} forged (no token), {s['unauthenticated']} unauthenticated, {s['bad_seq']} beyond the seq "
        f"window, {s['replayed']} replayed; {s['owner_timeouts']} silent owner(s) nulled, {s['safe_acks']} safe "
        f"command(s) acknowledged; {server.sched}",
        file=sys.stderr,
    )
    if server.error:
        raise EhatrackError(f"the HIL server stopped: {server.error}")
    return 0


def run_realtime_cmd(args) -> int:
    import numpy as np

    from ehatrack.errors import EhatrackError
    from ehatrack.experiment.config import load_config
    from ehatrack.experiment.metrics import tracking_metrics
    from ehatrack.experiment.plant_config import PlantConfig, build_plant
    from ehatrack.experiment.trajectory import paper_trajectory
    from ehatrack.realtime.loop import LocalPlantIO, PlantIO, UdpPlantIO, run_realtime
    from ehatrack.runtime.simulate import SimulationResult
    from ehatrack.spec.files import load_spec

    spec = load_spec(args.spec)
    traj = load_config(args.config).trajectory if args.config else paper_trajectory(spec.ts)
    if abs(traj.ts - spec.ts) > 1e-12:
        raise EhatrackError(f"the trajectory is sampled at {traj.ts} s, the controller at {spec.ts} s")
    n = traj.r.size
    if args.duration is not None:
        if duration(args.duration) > n * spec.ts + 1e-9:
            raise EhatrackError(f"--duration {args.duration:g} s is longer than the trajectory ({n * spec.ts:g} s)")
        n = min(n, round(args.duration / spec.ts))
    if args.hil:
        io: PlantIO = UdpPlantIO(*parse_host_port(args.hil, "--hil"))
        where = f"hil {args.hil}"
    else:
        seed(args.seed)
        io = LocalPlantIO(build_plant(PlantConfig(kind=args.local, seed=args.seed)))
        where = f"local {args.local}"
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)  # before the first sample, not after the run

    from ehatrack.reporting.progress import Progress

    bar = Progress(n * spec.ts, f"realtime {spec.name} on {where}", enabled=not (args.quiet or args.json), unit="s")

    def progress(k, overruns):
        bar.update(k * spec.ts, f"{overruns} overrun{'s' if overruns != 1 else ''}")

    try:
        res = run_realtime(spec, io, traj.r[:n], pace=not args.no_pace, progress=progress)
        progress(n, res.overruns)
    finally:
        bar.close()
    sim = SimulationResult(res.time, res.r, res.y, res.y, res.u, res.u, np.zeros(n), np.zeros(n), spec.name)
    from dataclasses import replace as dc_replace

    windows = tuple(w for w in traj.hold_windows if w[1] <= n * spec.ts + 1e-9)
    m = tracking_metrics(sim, dc_replace(traj, hold_windows=windows))
    doc: dict = {
        "controller": spec.name,
        "samples": n,
        "ts": spec.ts,
        "timing": res.timing(),
        "results": {k: m[k] for k in ("rmse", "sse", "max_error", "control_tv")},
    }
    if args.out:
        from ehatrack.fileio import write_atomic

        log_path = write_atomic(
            args.out / "realtime_log.csv",
            "t,r,y,u,compute_us,lateness_us,io_us\n"
            + "".join(
                f"{row[0]:.9g},{row[1]:.9g},{row[2]:.9g},{row[3]:.9g},{row[4]:.9g},{row[5]:.9g},{row[6]:.9g}\n"
                for row in zip(res.time, res.r, res.y, res.u, res.compute_us, res.lateness_us, res.io_us, strict=True)
            ),
        )
        html = _report(args, spec, res, m, windows, where, log_path)
        doc["report"] = {"html": str(html), "log": str(log_path)}
    if args.json:
        print(dumps(doc))
    else:
        t = doc["timing"]
        print(
            f"{spec.name}: {n} samples at {spec.ts * 1e3:g} ms; compute mean {t['compute_mean_us']:.1f} us, "
            f"max {t['compute_max_us']:.1f} us; I/O max {t['io_max_us']:.0f} us; start lateness p99 "
            f"{t['lateness_p99_us']:.0f} us, max {t['lateness_max_us']:.0f} us; overruns {t['overruns']}"
        )
        print(f"RMSE {m['rmse']:.4f} mm, max |e| {m['max_error']:.4f} mm")
        if args.out:
            print(f"report {doc['report']['html']}")
    return 0


def _report(args, spec, res, metrics, windows, where, log_path):
    """The Python loop's figures and HTML page (the same layout as `ehatrack run`'s)."""
    import numpy as np

    from ehatrack import __version__
    from ehatrack.realtime.figures import write_run_figures
    from ehatrack.realtime.html_report import run_report, write_report

    n = res.time.size
    log = {
        "k": np.arange(n, dtype=float),
        "t": res.time,
        "r": res.r,
        "y": res.y,
        "u": res.u,
        "fault": np.zeros(n),
        # unpaced, the lateness is not measured: left out of the figure and table rather than drawn as zeros
        "lateness_us": np.full(n, np.nan) if args.no_pace else res.lateness_us,
        "compute_us": res.compute_us,
        "io_us": res.io_us,
    }
    title = f"{spec.name} on {where} (Python loop), {n} samples"
    figures = write_run_figures(args.out, "realtime", log, title, spec.ts)
    pace = "paced by the wall clock (sleep, then spin to the deadline)" if not args.no_pace else "not paced (--no-pace)"
    settings = {
        "controller": spec.name,
        "spec file": f"`{args.spec.name}`",
        "reference": f"the trajectory of `{args.config.name}`" if args.config else "the paper's trajectory",
        "I/O": f"HIL server `{args.hil}` (protocol v3)" if args.hil else f"in-process {args.local} plant",
        "period": f"{spec.ts * 1e3:g} ms",
        "duration": f"{n * spec.ts:g} s ({n} samples)",
        "pacing": pace,
        "scheduling": "normal (the Python loop asks for no SCHED_FIFO)",
        "memory": "not locked (no mlockall); the garbage collector is off during the loop",
    }
    warnings = [
        "A prototyping loop: Python on the normal scheduler, without SCHED_FIFO or locked memory, and without "
        "the C loop's stroke guard, watchdog and safe state. On a rig use `ehatrack run`."
    ]
    if res.overruns:
        warnings.append(f"{res.overruns} sample(s) started more than one period ({spec.ts * 1e3:g} ms) late.")
    if args.no_pace:
        warnings.append("Not paced (--no-pace): faster than real time, and the wake-up lateness is not measured.")
    rep = run_report(
        f"Real-time run (Python loop): {spec.name} on {where}",
        f"`ehatrack realtime`, {n} samples at {spec.ts * 1e3:g} ms",
        settings,
        log,
        spec.ts,
        metrics,
        windows,
        {"overruns (started over one period late)": res.overruns},
        (),
        None,
        [
            (figures[0], "Tracking: reference and measured position, tracking error, valve command."),
            (figures[1], "Loop timing per sample (µs) and its distribution; the dashed line is one period."),
        ],
        warnings,
        [f"log `{log_path.name}`: columns t, r, y, u, compute_us, lateness_us, io_us"],
        f"ehatrack {__version__}",
        fault_handling=False,
    )
    return write_report(rep, args.out, "realtime")[0]
