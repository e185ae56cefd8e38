"""Bad-input campaign: thousands of broken files and options through the real command line.

Run from the repository root (``.venv/bin/python tests/corpus/campaign.py [--out DIR]``).
Every input here is wrong by construction (a wrong type, an unknown key, a
value outside its range, a file that is not what it claims to be, an option
value that cannot work).  Each is run through ``ehatrack.cli.main`` in this
process with a time limit, and classified:

* refused: exit code 2 and exactly one line on stderr starting ``ehatrack: error:``;
* traceback or internal error: exit code 1, or a line that is not one of ours;
* accepted: exit code 0 -- a silently accepted mistake;
* hang: no answer within the time limit.

It prints the counts per file kind and per command, and writes every message
to ``messages.txt`` in ``--out`` so that they can be read.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import json
import signal
import sys
import tempfile
import tomllib
from collections import Counter, defaultdict
from pathlib import Path

import tomli_w

from ehatrack.cli import main

ROOT = Path(__file__).resolve().parents[2]
TIMEOUT_S = 60

BAD_VALUES = {
    "true": True,
    "string-number": "10",
    "string": "big",
    "empty-list": [],
    "table": {"x": 1},
    "nan": float("nan"),
    "inf": float("inf"),
    "-inf": float("-inf"),
    "huge-int": 10**400,
    "1e300": 1e300,
    "-1e300": -1e300,
    "ragged": [1.0, [2.0, 3.0]],
    "strings": ["a", "b"],
}


class _Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise _Timeout


def run(argv: list[str]) -> tuple[str, str]:
    """(class, stderr) of one command line."""
    err, out = io.StringIO(), io.StringIO()
    signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(TIMEOUT_S)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse refusing an option
                code = exc.code if isinstance(exc.code, int) else 2
    except _Timeout:
        return "hang", ""
    finally:
        signal.alarm(0)
    text = err.getvalue().strip()
    lines = [ln for ln in text.splitlines() if ln.strip()]
    last = lines[-1] if lines else ""
    if code == 0:
        return "accepted", text
    if code == 2 and not argv and lines and lines[0].startswith("usage:"):
        return "refused", lines[0]  # no command: the help, exit 2
    if code == 2 and (
        (len(lines) == 1 and last.startswith("ehatrack: error: "))
        or (last.startswith("ehatrack") and ": error: " in last and lines[0].startswith("usage:"))
    ):
        return "refused", last
    if "Traceback" in text or "internal error" in text or code == 1:
        return "traceback", text
    return "unclear", text


def _leaves(d, prefix=()):
    for k, v in d.items():
        if isinstance(v, dict) and v:
            yield from _leaves(v, (*prefix, k))
        yield (*prefix, k)


def _get_parent(d, path):
    for k in path[:-1]:
        d = d[k]
    return d


def _typo(key: str) -> str:
    return key[:-1] if len(key) > 2 else key + "x"


def document_mutations(doc: dict, skip=()) -> list[tuple[str, dict]]:
    """Definitely-wrong variants of a valid document: bad values, dropped letters, unknown keys."""
    out = []
    for path in _leaves(doc):
        if path[0] in skip:
            continue
        name = ".".join(path)
        for label, value in BAD_VALUES.items():
            d = copy.deepcopy(doc)
            old = _get_parent(d, path)[path[-1]]
            if isinstance(old, dict) and label != "string":
                continue
            if path[-1] == "name" and label in ("string", "string-number"):
                continue  # a free-text label: any text is right
            if old == value or (path[0] == "info"):
                continue  # no change, or free-form notes: not a mistake
            if isinstance(old, str) and label == "string":
                value = old + "_typo"
            _get_parent(d, path)[path[-1]] = value
            out.append((f"{name}={label}", d))
        d = copy.deepcopy(doc)
        parent = _get_parent(d, path)
        parent[_typo(path[-1])] = parent.pop(path[-1])
        out.append((f"{name}:typo", d))
    for table in [k for k, v in doc.items() if isinstance(v, dict) and k != "info"] + [""]:
        d = copy.deepcopy(doc)
        (d[table] if table else d)["colour"] = 1.0
        out.append((f"{table or 'top'}:unknown-key", d))
    d = copy.deepcopy(doc)
    d["extras"] = {"a": 1}
    out.append(("unknown-table", d))
    return out


def _write(path: Path, doc: dict) -> Path:
    if path.suffix == ".json":
        path.write_text(json.dumps(doc))
    else:
        try:
            path.write_text(tomli_w.dumps(doc))
        except (TypeError, ValueError):  # TOML cannot hold it (None, NaN in some writers): JSON-like text
            return None
    return path


def file_kinds(tmp: Path):
    """(kind, command, label, argv) for every broken file."""
    from ehatrack.design.api import DesignParams, design, design_all
    from ehatrack.spec.files import save_spec

    specs = {
        **design_all(),
        "DOB": design(None, "dsmc", DesignParams(disturbance_noise=0.01), "DOB"),
        "BL": design(None, "dsmc", DesignParams(switching="boundary", boundary=2.0), "BL"),
    }
    n = 0
    for sname, spec in specs.items():
        base = spec.to_dict()
        for label, doc in document_mutations(base, skip=("info",)):
            for ext in (".toml", ".json"):
                n += 1
                p = _write(tmp / f"spec{n}{ext}", doc)
                if p is not None:
                    yield "spec file", "export", f"{sname}:{label}{ext}", ["export", str(p), "-o", str(tmp / "o.h")]
    # spec-specific semantic mistakes
    semantic = {
        "unstable-ff": lambda d: d["feedforward"].update(a=[1.0, -2.0]),
        "bad-K": lambda d: d["law"].update(k=[5.0, 1.0, 1.0]),
        "zero-observer": lambda d: d["observer"].update(gain=[0.0, 0.0, 0.0]),
        "unstable-model": lambda d: d["model"].update(den=[1.0, -3.0, 1.0, 0.2]),
        "boundary-with-sign": lambda d: d["law"].update(boundary=2.0),
        "pid-table-in-state": lambda d: d.update(pid={"kp": 1.0}),
        "u-order": lambda d: d["limits"].update(u_min=5.0, u_max=-5.0),
        "y-order": lambda d: d["limits"].update(y_min=100.0, y_max=0.0),
        "fault-outside": lambda d: d["limits"].update(u_fault=9.0, u_max=5.0),
        "preview-17": lambda d: d["feedforward"].update(preview=17),
        "long-b": lambda d: d["feedforward"].update(b=[0.01] * 30),
        "order-9": lambda d: d["model"].update(den=[1.0] + [0.0] * 9, num=[0.0] * 9 + [1.0]),
        "name-injection": None,
    }
    for label, change in semantic.items():
        if change is None:
            continue
        d = copy.deepcopy(specs["DSMC"].to_dict())
        change(d)
        n += 1
        p = _write(tmp / f"spec{n}.toml", d)
        yield "spec file", "export", f"semantic:{label}", ["export", str(p), "-o", str(tmp / "o.h")]
    for label, raw in {
        "not-toml": b"[controller\nkind=",
        "binary": b"\x89PNG\r\n\x1a\n\x00\x00",
        "empty": b"",
        "json-list": b"[1, 2, 3]",
        "json-nan": b'{"controller": {"kind": "pid", "ts": NaN}, "pid": {"kp": 1}}',
        "deep": b"[" * 50000 + b"]" * 50000,
    }.items():
        n += 1
        p = tmp / f"spec{n}.{'json' if label.startswith(('json', 'deep', 'binary')) else 'toml'}"
        p.write_bytes(raw)
        yield "spec file", "export", f"raw:{label}", ["export", str(p), "-o", str(tmp / "o.h")]
    good = save_spec(specs["DSMC"], tmp / "good.toml")
    for sym in ("int", "9x", "a-b", "sin", "M_PI", "_x", "EHA_OK", "x" * 80, "café", ""):
        yield (
            "spec file",
            "export",
            f"symbol:{sym[:10]}",
            ["export", str(good), "-o", str(tmp / "o.h"), "--symbol", sym],
        )
    for out in ("o.txt", "", "nodir/o.h", "o"):
        yield "spec file", "export", f"output:{out}", ["export", str(good), "-o", str(tmp / out)]

    # experiment configs (a short trajectory so that a mistaken acceptance would still finish)
    example = tomllib.loads((ROOT / "examples" / "experiment.toml").read_text())
    example["trajectory"].update(points=[40.0, 60.0], duration=8.0, transition=1.0)
    example.pop("metrics")
    example["metrics"] = {"rmse_window": [0.0, 8.0]}
    for label, doc in document_mutations(example):
        if label.startswith("trajectory.points=") and label.endswith("1e300"):
            pass
        n += 1
        p = _write(tmp / f"cfg{n}.toml", doc)
        if p is not None:
            yield (
                "experiment config",
                "reproduce",
                label,
                ["reproduce", "--config", str(p), "--quiet", "--json", "--out", str(tmp / "o")],
            )
    for label, extra in {
        "duration-1e9": {"trajectory": {"duration": 1e9}},
        "points-outside": {"trajectory": {"points": [320.0]}},
        "rmse-after-end": {"metrics": {"rmse_window": [0.0, 300.0]}},
        "order-2000": {"model": {"num": [0.0, 1.0], "den": [1.0] + [0.0] * 2000, "ts": 0.005}},
        "twin-stroke-90": {"plant": {"kind": "twin", "overrides": {"stroke_mm": 50.0}}},
        "supply-1e9": {"plant": {"kind": "twin", "overrides": {"supply_bar": 1e9}}},
        "zero-radius-20": {"design": {"zero_radius": 20.0}},
        "boundary-sign": {"design": {"switching": "sign", "boundary": 1.0}},
        "csv-missing": {"trajectory": {"csv": "missing.csv"}},
        "model-file-missing": {"model": {"file": "missing.toml"}},
        "controllers-missing": {"controllers": {"X": "missing.toml"}},
    }.items():
        d = copy.deepcopy(example)
        for t, v in extra.items():
            d[t] = (
                v
                if (t in ("plant", "controllers", "model") and "kind" in v) or t in ("controllers", "model")
                else {**d.get(t, {}), **v}
            )
        if "plant" in extra:
            d["plant"] = extra["plant"]
        n += 1
        p = _write(tmp / f"cfg{n}.toml", d)
        yield (
            "experiment config",
            "reproduce",
            f"semantic:{label}",
            ["reproduce", "--config", str(p), "--quiet", "--json", "--out", str(tmp / "o")],
        )

    # twin parameter files
    from ehatrack.twin.params import default_params

    twin = default_params().to_dict()
    for label, doc in document_mutations(twin):
        n += 1
        p = _write(tmp / f"twin{n}.toml", doc)
        if p is not None:
            yield "twin parameters", "twin check", label, ["twin", "check", str(p)]
    for key, value in {
        "supply_bar": 1e9,
        "mass_kg": 1e-9,
        "dead_volume_a_cm3": 1e-9,
        "stroke_mm": 1e-6,
        "bulk_modulus_mpa": 1e6,
        "rated_flow_l_min": 1e6,
        "coulomb_n": 1e5,
        "force_n": 1e6,
        "natural_frequency_rad_s": 1e8,
        "overlap": 0.9,
        "noise_mm": 1e3,
        "endstop_stiffness_n_m": 1.0,
        "tank_bar": 0.0,
        "damping": 100.0,
    }.items():
        d = copy.deepcopy(twin)
        for sec in d.values():
            if key in sec:
                sec[key] = value
        n += 1
        p = _write(tmp / f"twin{n}.toml", d)
        yield "twin parameters", "twin check", f"implausible:{key}", ["twin", "check", str(p)]

    # model files
    model = {
        "format": "ehatrack.model",
        "version": 1,
        "model": {
            "b": [-0.03093, 0.3836, -0.2738],
            "a": [1.0, -1.887, 1.056, -0.1695],
            "nk": 1,
            "ts": 0.005,
            "name": "m",
        },
    }
    for label, doc in document_mutations(model):
        for ext in (".toml", ".json"):
            n += 1
            p = _write(tmp / f"model{n}{ext}", doc)
            if p is not None:
                yield "model file", "design --model", f"{label}{ext}", ["design", "dsmc", "--model", str(p)]
    for label, m in {
        "nk-1e10": {"nk": 10**10},
        "b-500": {"b": [0.1] * 500},
        "order-12": {"a": [1.0] + [0.0] * 11 + [0.1]},
        "a0-2": {"a": [2.0, 0.5]},
        "zero-at-1": {"b": [1.0, -1.0]},
        "b-zero": {"b": [0.0]},
    }.items():
        d = copy.deepcopy(model)
        d["model"].update(m)
        n += 1
        p = _write(tmp / f"model{n}.json", d)
        yield "model file", "design --model", f"semantic:{label}", ["design", "dsmc", "--model", str(p)]

    # campaign files, through `ehatrack tune` (it reads the whole file, [tune] included, before any run)
    campaign = {
        "campaign": {"name": "bad", "seed": 3, "draws": 2, "combine": "factorial", "batch": 0},
        "plant": {"kind": "linear"},
        "trajectory": {"points": [60.0, 110.0], "start": 60.0, "duration": 4.0, "transition": 1.0},
        "trajectories": {"a": {"points": [60.0, 90.0], "start": 60.0, "duration": 4.0, "transition": 1.0}},
        "controllers": {"DSMC": {"design": "dsmc", "grid": {"dsmc_rho": [100.0, 200.0]}}, "LQR": {"design": "lqr"}},
        "grid": {"deadband": {"values": [0.05, 0.2], "unit": "V"}},
        "random": {"noise": {"params": ["noise_std"], "dist": "uniform", "low": 0.01, "high": 0.05}},
        "metrics": {"names": ["rmse", "control_tv"], "rmse_window": [0.0, 4.0]},
        "tune": {
            "controller": "LQR",
            "trials": 2,
            "seed": 1,
            "metric": "rmse",
            "cost": "max",
            "tv_weight": 0.001,
            "parallel": 0,
            "params": {"lqr_r": {"low": 1.0, "high": 100.0, "log": True}},
        },
    }
    free = {"unit", "name"}  # free text: any string is right

    def named(label: str) -> bool:  # a new name for an entry that says what it sets is no mistake
        head = label.split("=")[0].split(":")[0].split(".")
        return label.endswith(":typo") and len(head) == 2 and head[0] in ("controllers", "random", "trajectories")

    for label, doc in document_mutations(campaign):
        key = label.split("=")[0].split(":")[0].split(".")[-1]
        if named(label) or (key in free and label.endswith(("=string", "=string-number"))):
            continue
        n += 1
        p = _write(tmp / f"campaign{n}.toml", doc)
        if p is not None:
            yield "campaign file", "tune", label, ["tune", str(p), "--out", str(tmp / f"co{n}"), "--workers", "0"]

    # data files
    import numpy as np
    import scipy.io

    raws = {
        "empty.csv": b"",
        "binary.csv": b"\x89PNG\r\n\x1a\n\x00\x00\xff",
        "toml.csv": b"[model]\nb = [1]\n",
        "semicolon.csv": b"t;u;y\n0;1;2\n0.005;1;2\n",
        "header-only.csv": b"t,u,y\n",
        "huge.csv": b"t,u,y\n0,1e300,2\n0.005,1,2\n0.01,1,3\n",
        "text-cell.csv": b"t,u,y\n0,1,2\n0.005,x,2\n",
        "ragged.csv": b"t,u,y\n0,1\n0.005,1,2\n",
        "nonuniform.csv": b"t,u,y\n0,1,2\n0.005,1,2\n0.5,1,2\n",
        "decreasing.csv": b"t,u,y\n0,1,2\n0.005,1,2\n0.001,1,2\n",
        "nan.csv": b"t,u,y\n0,nan,2\n0.005,1,2\n",
        "dup-header.csv": b"t,u,u\n0,1,2\n",
        "numeric-header.csv": b"0,1,2\n0,1,2\n",
        "no-u.csv": b"t,v,y\n0,1,2\n0.005,1,2\n",
        "empty.mat": b"",
        "junk.mat": b"not a mat file at all",
        "hdf5.mat": b"\x89HDF\r\n\x1a\n" + b"\x00" * 100,
        "twin.csv": (ROOT / "src/ehatrack/data/twin_default.toml").read_bytes(),
    }
    for name, raw in raws.items():
        p = tmp / name
        p.write_bytes(raw)
        yield "data file", "identify", name, ["identify", str(p)]
    scipy.io.savemat(tmp / "matrix.mat", {"x": np.zeros((3, 3))})
    scipy.io.savemat(tmp / "strings.mat", {"u": "abc", "y": "def"})
    for name in ("matrix.mat", "strings.mat"):
        yield "data file", "identify", name, ["identify", str(tmp / name)]


def option_cases(tmp: Path):
    """(command, label, argv) for bad option values."""
    from ehatrack.design.api import design_all
    from ehatrack.spec.files import save_spec

    spec = str(save_spec(design_all()["DSMC"], tmp / "opt_spec.toml"))
    bad_numbers = ["nan", "inf", "-inf", "-1", "0", "1e400", "abc", "1e308", "-0"]
    numeric = {
        "design dsmc": [
            ["design", "dsmc", o, v]
            for o in (
                "--q",
                "--r",
                "--boundary",
                "--exponent",
                "--zero-radius",
                "--input-noise",
                "--sensor-noise",
                "--u-limit",
                "--ts",
            )
            for v in bad_numbers
        ]
        + [["design", "dsmc", "--rho", v] for v in ("nan", "inf", "-1", "1e400", "abc", "1e308")],  # 0: no switching
        "design lqr": [["design", "lqr", "--r", v] for v in bad_numbers]
        + [["design", "lqr", "--q-diag", v] for v in ("1,1", "nan,1,1", "a,b,c", "", ",,,", "1," * 100)],
        "design pid": [["design", "pid", o, v] for o in ("--kp", "--ki", "--kd", "--alpha") for v in bad_numbers],
        "design (combinations)": [
            ["design", "dsmc", "--c", "1,2,3"],
            ["design", "dsmc", "--q", "100"],
            ["design", "dsmc", "--c", "1,x", "--q", "1"],
            ["design", "dsmc", "--c", "1,-1,0.3", "--sliding-poles", "0.5,0.5", "--q", "100"],
            ["design", "pid", "--zn", "classic", "--kp", "1"],
            ["design", "dsmc", "--switching", "boundary"],
            ["design", "dsmc", "-o", str(tmp)],
            ["design", "dsmc", "-o", str(tmp / "x.yaml")],
            ["design", "dsmc", "--model", str(tmp / "missing.toml")],
            ["design", "dsmc", "--sliding-poles", "2,3", "--q", "100"],
            ["design", "dsmc", "--c", "1,-1,0.3", "--q", "300"],
            ["design", "dsmc", "--feedforward", "inverse"],
        ],
        "reproduce": [
            ["reproduce", "--seed", v, "--plant", "linear", "--quiet"] for v in ("-1", "abc", "1e400", str(2**70))
        ]
        + [
            ["reproduce", "--config", str(tmp / "missing.toml")],
            ["reproduce", "--model", str(tmp / "nope.json")],
            ["reproduce", "--config", spec],
        ],
        "identify": [
            ["identify", "--from-twin", o, v]
            for o in ("--samples", "--kp", "--amplitude", "--r0")
            for v in ("nan", "-1", "0", "1e400", "abc", "100000000000")
        ]
        + [["identify", "--from-twin", "--seed", v] for v in ("-1", "abc", "1e400", str(2**70))]
        + [["identify", "--from-twin", "--orders", v] for v in ("3,3", "a,b,c", "-1,3,1", "100,100,1", "3,3,0")]
        + [["identify", "--from-twin", "--validation", v] for v in ("1.5", "-0.1", "nan")]
        + [["identify", str(tmp / "missing.csv")], ["identify"], ["identify", "--from-twin", "--select", "aic"]],
        "twin": [
            ["twin", "check", str(tmp / "missing.toml")],
            ["twin", "check", spec],
            ["twin", "calibrate", "--params", str(tmp / "missing.toml"), "--out", str(tmp / "o")],
        ],
        "hil": [["hil", "--port", v] for v in ("70000", "-1", "abc", "99999999999", "65536")]
        + [["hil", "--host", v, "--port", "5599"] for v in ("", "no such host!", "999.1.1.1")]
        + [["hil", "--seed", "-1"], ["hil", "--twin-params", str(tmp / "missing.toml")]],
        "realtime": [
            ["realtime", spec, "--hil", v, "--no-pace"]
            for v in ("127.0.0.1:99999", "127.0.0.1:0", "nohost", ":5555", "127.0.0.1:", "127.0.0.1:abc")
        ]
        + [
            ["realtime", spec, "--local", "linear", "--duration", v, "--no-pace"]
            for v in ("nan", "-1", "0", "1e12", "inf")
        ]
        + [
            ["realtime", spec, "--local", "linear", "--seed", "-1"],
            ["realtime", str(tmp / "missing.toml"), "--local", "twin"],
        ],
        "robustness": [
            ["robustness", "--config", str(tmp / "missing.toml")],
            ["robustness", "--model", str(tmp / "x.json")],
        ],
        "variants": [
            ["variants", "--transition", v, "--plant", "linear", "--quiet"] for v in ("nan", "-1", "1e9", "500")
        ]
        + [["variants", "--config", str(tmp / "missing.toml")]],
        "campaign": [["campaign", str(tmp / "missing.toml")], ["campaign", spec]]
        + [["campaign", spec, "--workers", v] for v in ("-1", "abc", "100000")],
        "tune": [["tune", str(tmp / "missing.toml")], ["tune", spec]],
        "export": [["export", spec, "-o", str(tmp / "o.h"), "--symbol", v] for v in ("for", "1x", "x y")],
        "schema": [["schema", "nope"], ["schema"]],
        "top level": [[], ["nosuchcommand"], ["--nope"], ["design"], ["design", "mpc"]],
    }
    for cmd, cases in numeric.items():
        for argv in cases:
            yield cmd, " ".join(argv[1:])[:60], argv


def main_campaign(out: Path, only: str = "") -> int:
    out.mkdir(parents=True, exist_ok=True)
    counts: dict[str, Counter] = defaultdict(Counter)
    messages = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        cases = [(f"{kind} ({cmd})", label, argv) for kind, cmd, label, argv in file_kinds(tmp)]
        cases += [(f"option: {cmd}", label, argv) for cmd, label, argv in option_cases(tmp)]
        cases = [c for c in cases if only in c[0]]
        for i, (group, label, argv) in enumerate(cases):
            cls, text = run(argv)
            counts[group][cls] += 1
            messages.append(f"[{cls}] {group} | {label}\n    {text[:600]}")
            if i % 200 == 0:
                print(f"{i}/{len(cases)}", file=sys.stderr, flush=True)
    (out / "messages.txt").write_text("\n".join(messages) + "\n")
    print(
        f"{'inputs':38s} {'tried':>6s} {'refused':>8s} {'traceback':>10s} {'hang':>5s} {'accepted':>9s} {'unclear':>8s}"
    )
    total = Counter()
    for group in sorted(counts):
        c = counts[group]
        total.update(c)
        print(
            f"{group:38s} {sum(c.values()):6d} {c['refused']:8d} {c['traceback']:10d} {c['hang']:5d} "
            f"{c['accepted']:9d} {c['unclear']:8d}"
        )
    print(
        f"{'total':38s} {sum(total.values()):6d} {total['refused']:8d} {total['traceback']:10d} {total['hang']:5d} "
        f"{total['accepted']:9d} {total['unclear']:8d}"
    )
    return 0


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/badinputs"))
    ap.add_argument("--only", default="", metavar="TEXT", help="run only the groups whose name holds TEXT")
    a = ap.parse_args()
    sys.exit(main_campaign(a.out, a.only))
