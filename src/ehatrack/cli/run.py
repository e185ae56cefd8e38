"""``ehatrack run``: a spec on a rig with the C real-time loop (fail-safe, streamed log, report)."""

from __future__ import annotations

import sys
from pathlib import Path

from ehatrack.cli.common import dumps

#: Where the paper's trajectory starts for a run: inside the default stroke guard
#: ([5, 295] mm), not at the end stop where the paper's figure starts.
RUN_START_MM = 10.0


def register(sub) -> None:
    r = sub.add_parser(
        "run",
        help="run a controller spec on a rig: the C real-time loop with fail-safe behaviour",
        description="Run a ControllerSpec with the C real-time loop (absolute deadlines, SCHED_FIFO and "
        "locked memory where permitted) against a HIL plant (udp:HOST:PORT, see `ehatrack hil`), an "
        "in-process plant (sim:twin, sim:linear) or a DAQ card (comedi:DEVICE).  Stroke guard, "
        "measurement plausibility, communication watchdog and a safe valve command on every way out are "
        "on; the log streams to OUT/rt_log.csv; the report (OUT/run.json, OUT/run.html with OUT/run.md, "
        "OUT/run.png and OUT/run_timing.png) is written even when the run ends on a fault.  Progress goes "
        "to stderr (a bar on a terminal) unless --json or --quiet.  Before the first sample it measures the "
        "machine's timer wake-up latency for about a second (as cyclictest does); --profile desktop sizes the "
        "deadlines and the watchdog from it, for HIL simulation on an ordinary PC.  The safe command written "
        "at the end is confirmed by the plant side (the HIL server acknowledges it) or the run says it is not.  "
        "SIGINT/SIGTERM stop it safe (a second one skips the safe ramp); SIGUSR1 is an e-stop (a fault).  "
        "Exit 0: no fault; 3: ended by a fault; 4: the safe command was not confirmed; 2: bad input; "
        "128+N: signal N.",
    )
    r.add_argument("spec", type=Path, help="controller spec (.toml/.json) from `ehatrack design`")
    r.add_argument(
        "--io",
        required=True,
        metavar="udp:HOST:PORT|sim:twin|sim:linear|comedi:DEVICE",
        help="the I/O driver: a HIL server, an in-process plant, or a Comedi DAQ device",
    )
    r.add_argument("--duration", type=float, help="seconds to run (default: the whole reference)")
    r.add_argument("--out", type=Path, default=Path("out/run"), help="folder for the log and report (out/run)")
    r.add_argument("--rig", type=Path, help="rig file (TOML): stroke, watchdog, safe command, DAQ channels")
    r.add_argument("--config", type=Path, help="experiment TOML (its [trajectory] is the reference)")
    r.add_argument("--twin-params", type=Path, help="twin parameter file (sim:twin, and the default stroke)")
    r.add_argument("--seed", type=int, default=1, help="sensor-noise seed of a sim plant")
    r.add_argument(
        "--profile",
        choices=("rig", "desktop"),
        default="rig",
        help="rig: the rig file's hard deadlines (default); desktop: deadlines and watchdog sized from the "
        "measured wake-up latency, for HIL simulation on an ordinary PC",
    )
    r.add_argument(
        "--key", type=Path, metavar="FILE", help="the HIL server's shared key (udp): every datagram authenticated"
    )
    r.add_argument("--json", action="store_true", help="print the run's JSON document (and no progress)")
    r.add_argument("--quiet", action="store_true", help="no progress bar or lines")
    r.add_argument(
        "--export-rt",
        type=Path,
        metavar="FILE",
        help="do not run: write FILE (and FILE.ref.txt) for the standalone `eharun FILE` (no Python on the rig)",
    )
    r.set_defaults(func=run)


def run(args) -> int:
    import math
    import signal

    from ehatrack.errors import EhatrackError
    from ehatrack.experiment.config import load_config
    from ehatrack.experiment.trajectory import paper_trajectory
    from ehatrack.realtime.executor import parse_io
    from ehatrack.realtime.rig import RigConfig, load_rig
    from ehatrack.realtime.rigrun import RigRun
    from ehatrack.spec.files import load_spec

    io = parse_io(args.io)
    spec = load_spec(args.spec)
    rig = load_rig(args.rig) if args.rig else RigConfig()
    twin_params = None
    if args.twin_params:
        from ehatrack.twin import load_params

        twin_params = load_params(args.twin_params)
    notes = []
    if args.config:
        traj = load_config(args.config).trajectory
        reference = f"the trajectory of `{args.config.name}`"
    else:
        traj = paper_trajectory(spec.ts, start=RUN_START_MM)
        reference = f"the paper's trajectory from rest at {RUN_START_MM:g} mm"
        notes.append(f"reference: {reference}")
    if abs(traj.ts - spec.ts) > 1e-12:
        raise EhatrackError(f"the trajectory is sampled at {traj.ts} s, the controller at {spec.ts} s")
    n = traj.r.size
    if args.duration is not None:
        if not (math.isfinite(args.duration) and args.duration > 0):
            raise EhatrackError("--duration must be a positive number of seconds")
        if args.duration > n * spec.ts + 1e-9:
            raise EhatrackError(f"--duration {args.duration:g} s is beyond the reference ({n * spec.ts:g} s)")
        n = max(1, round(args.duration / spec.ts))
    settings = {"spec file": f"`{args.spec.name}`", "reference": reference}
    if args.rig:
        settings["rig file"] = f"`{args.rig.name}`"
    key = b""
    if args.key:
        from ehatrack.realtime.key import load_key

        key = load_key(args.key, warn=lambda msg: notes.append(f"warning: {msg}"))
        settings["HIL key"] = f"`{args.key.name}` (every datagram authenticated)"
    session = RigRun(
        spec, io, traj.r[:n], args.out, rig=rig, twin_params=twin_params, seed=args.seed,
        hold_windows=traj.hold_windows, settings=settings, profile=args.profile, key=key,
    )  # fmt: skip
    if io.kind == "udp" and not key:
        from ehatrack.realtime.key import is_loopback

        if not is_loopback(io.host):
            notes.append(
                f"warning: {io.host} is not this machine and no --key is set: anyone on that network who "
                "reads the traffic can take the session (give both sides the same --key FILE)"
            )
    session.measure()  # the machine's wake-up latency, and the profile's deadlines from it
    for note in [*notes, *session.notes]:
        print(f"ehatrack run: {'' if note.startswith('warning:') else 'note: '}{note}", file=sys.stderr)
    if args.export_rt:
        from ehatrack.realtime.rtconf import write_rt_config
        from ehatrack.twin import default_params

        path = write_rt_config(
            args.export_rt, session.spec, session.config, io, session.ref, twin_params or default_params(),
            rig.comedi,
        )  # fmt: skip
        print(f"wrote {path} and {path.name}.ref.txt: run `eharun {path} --out DIR`")
        return 0
    from ehatrack.reporting.progress import Progress

    bar = Progress(n * spec.ts, f"run {spec.name} on {io}", enabled=not (args.quiet or args.json), unit="s")

    def progress(k, overruns):
        bar.update(min(k, n) * spec.ts, f"{overruns} overrun{'s' if overruns != 1 else ''}")

    # SIGINT / SIGTERM end the run in its safe state (the C loop writes the safe command)
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1)}
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _f: session.request_stop(signum, signal.Signals(signum).name))
    signal.signal(signal.SIGUSR1, lambda *_: session.estop())  # an external e-stop
    try:
        res = session.run(progress=progress)
    finally:
        bar.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    doc = res.doc
    if args.json:
        print(dumps(doc))
    else:
        t, m = doc["timing"], doc["metrics"]
        print(
            f"{spec.name} on {io}: {res.stats.samples} samples at {spec.ts * 1e3:g} ms; lateness p50 "
            f"{t['lateness_p50_us']:.0f} us, p99 {t['lateness_p99_us']:.0f} us, max {t['lateness_max_us']:.0f} us; "
            f"compute max {t['compute_max_us']:.1f} us; overruns {t['overruns']}, lost {t['lost']}, "
            f"stale {t['stale']}"
        )
        print(f"RMSE {m['rmse']:.4f} mm, max |e| {m['max_error']:.4f} mm; log {doc['log']}")
        print(f"report {doc['report']['html']}")
    confirmed = doc["safe_command_confirmed"]
    for f in doc["faults"]:
        print(
            f"ehatrack run: FAULT {f['cause']} at sample {f['sample']} (t = {f['time']:.3f} s)"
            + (f": {f['origin']}" if f.get("origin") else "")
            + f"; valve command set to {doc['safe_command']:g} V",
            file=sys.stderr,
        )
    if doc["stop"] == "request":
        print(
            f"ehatrack run: stopped by {doc['signal'] or 'request'}; safe command written"
            + ("" if confirmed else ", not confirmed"),
            file=sys.stderr,
        )
    check = doc["latency_check"]
    if check and check["exceeded"]:
        print(f"ehatrack run: warning: {check['note']}", file=sys.stderr)
    sc = doc["safe_confirmation"]
    if confirmed:
        print(
            f"ehatrack run: safe command {doc['safe_command']:g} V {sc['evidence']} "
            f"({sc['status']}, {sc['ms']:.2f} ms)",
            file=sys.stderr,
        )
    else:
        print(
            f"ehatrack run: SAFE STATE NOT CONFIRMED: the safe command {doc['safe_command']:g} V was written but not "
            f"acknowledged ({sc['error'] or sc['status']}); check the valve",
            file=sys.stderr,
        )
    return res.exit_code
