"""The command line never shows a traceback: bad input is one line and exit 2, a bug one line and exit 1."""

from __future__ import annotations

import subprocess
import sys

import pytest

from ehatrack import cli
from ehatrack.cli import main


def run_cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "ehatrack", *map(str, args)], capture_output=True, text=True, env=env)


def _boom(args):
    raise RuntimeError("something the code did not expect")


@pytest.fixture
def broken_export(monkeypatch):
    import ehatrack.cli.export as export

    monkeypatch.setattr(export, "run", _boom)
    real = export.register

    def register(sub):
        real(sub)
        sub.choices["export"].set_defaults(func=_boom)

    monkeypatch.setattr(export, "register", register)


def test_an_unexpected_error_is_one_line_that_says_where_to_report_it(broken_export, capsys, tmp_path):
    assert main(["export", "x.toml", "-o", str(tmp_path / "x.h")]) == cli.EXIT_BUG
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "internal error: RuntimeError: something the code did not expect" in err
    assert "in ehatrack.cli.test" not in err and cli.REPORT_TO in err and "--debug" in err


@pytest.mark.parametrize("where", ["front", "back"])
def test_debug_anywhere_adds_the_traceback(broken_export, capsys, tmp_path, where):
    args = ["export", "x.toml", "-o", str(tmp_path / "x.h")]
    args = ["--debug", *args] if where == "front" else [*args, "--debug"]
    assert main(args) == cli.EXIT_BUG
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "RuntimeError" in err
    assert err.strip().splitlines()[-1].startswith("ehatrack: internal error")


def test_bad_input_with_debug_shows_where_it_was_refused(capsys, tmp_path):
    assert main(["--debug", "export", str(tmp_path / "missing.toml"), "-o", str(tmp_path / "x.h")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().splitlines()[-1] == (
        f"ehatrack: error: no such spec file: {tmp_path / 'missing.toml'}"
    )


def test_no_traceback_in_a_real_process(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('[controller]\nkind = "pid"\nts = 0.005\n[pid]\nkp = 1.0\nswiching = "sign"\n')
    proc = run_cli("export", spec, "-o", tmp_path / "s.h")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr == "ehatrack: error: s.toml: unknown key pid.swiching (valid keys: kp, ki, kd, alpha)\n"


def test_help_does_not_load_numpy():
    code = "import sys; from ehatrack.cli import build_parser; build_parser(); print('numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_schema_command_prints_every_key(capsys):
    assert main(["schema", "spec"]) == 0
    out = capsys.readouterr().out
    for key in ("`switching`", "`u_max`", "`preview`", "`[feedforward]`"):
        assert key in out
    assert main(["schema", "spec", "--json"]) == 0
    import json

    js = json.loads(capsys.readouterr().out)
    assert js["properties"]["law"]["additionalProperties"] is False


# --- option parsing: helpers and the design command, property-based ---------------------------
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from ehatrack.cli.common import parse_floats, parse_host_port, parse_port  # noqa: E402
from ehatrack.errors import EhatrackError  # noqa: E402


def _budget(share: float) -> int:
    return max(5, int(settings.default.max_examples * share))


@given(st.one_of(st.integers(), st.text(max_size=12)))
def test_parse_port_accepts_exactly_1_to_65535(value):
    text = str(value)
    t = text.strip()
    ok = (t.isascii() and t.isdigit() and 1 <= int(t) <= 65535) if isinstance(value, str) else 1 <= value <= 65535
    try:
        port = parse_port(value)
    except EhatrackError as exc:
        assert not ok and "\n" not in str(exc)
        return
    assert ok and 1 <= port <= 65535


@given(st.text(max_size=30))
def test_parse_host_port_never_raises_anything_else(text):
    try:
        host, port = parse_host_port(text)
    except EhatrackError as exc:
        assert "--hil" in str(exc)
        return
    assert host and 1 <= port <= 65535 and f"{port}" in text


@given(st.text(max_size=40))
def test_parse_floats_gives_finite_numbers_or_a_message(text):
    try:
        vals = parse_floats(text, "--c")
    except EhatrackError as exc:
        assert str(exc).startswith("--c ")
        return
    assert vals and all(abs(v) < float("inf") for v in vals)


_OPTION_VALUES = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "1e400", "-0", "0", "-1", "abc", "", "1,2", "0x10", "1e-400"]),
    st.floats(allow_nan=False, allow_infinity=False, width=32).map(repr),
)
_DESIGN_OPTIONS = {
    "dsmc": ["--rho", "--r", "--zero-radius", "--input-noise", "--sensor-noise", "--u-limit", "--ts", "--q"],
    "lqr": ["--r", "--zero-radius", "--input-noise", "--sensor-noise", "--u-limit", "--q-diag"],
    "pid": ["--kp", "--ki", "--kd", "--alpha", "--u-limit"],
}


@settings(max_examples=_budget(0.6), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_design_options_end_in_a_spec_or_one_line(capsys, data):
    kind = data.draw(st.sampled_from(sorted(_DESIGN_OPTIONS)))
    opts = data.draw(st.lists(st.sampled_from(_DESIGN_OPTIONS[kind]), min_size=1, max_size=3, unique=True))
    argv = ["design", kind]
    for o in opts:
        argv += [f"{o}={data.draw(_OPTION_VALUES)}"]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse: not a number at all
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code in (0, 2), (argv, err)
    if code == 2:
        assert err[-1].startswith(("ehatrack: error:", "ehatrack design")) and "internal error" not in err[-1]


@pytest.mark.parametrize(
    "argv,fragment",
    [
        (["design", "pid", "--ki", "0.5"], "--ki goes with --kp"),
        (["design", "pid", "--kp", "nan"], "--kp must be a finite number"),
        (["design", "dsmc", "--boundary", "2"], "--boundary is the layer width of --switching boundary"),
        (["design", "dsmc", "--exponent", "0.3"], "--exponent is the power of --switching power"),
        (["design", "lqr", "--q-diag="], "--q-diag must be comma-separated finite numbers"),
        (["design", "dsmc", "--ts", "nan"], "--ts must be a finite number"),
        (["design", "dsmc", "--zero-radius", "20"], "--zero-radius = 20 is outside the admissible range"),
        (["design", "dsmc", "--rho", "-5"], "--rho = -5 1/s is outside"),
        (["design", "dsmc", "--u-limit", "50"], "--u-limit must be above 0 and at most 10 V"),
        # the reaching pole 1 - q Ts is a loop pole too: the clash is named, not "repeated more than rank(B)"
        (
            ["design", "dsmc", "--sliding-poles", "0.6,0.4", "--q", "120"],
            "--sliding-poles 0.4 is also the reaching pole 1 - q Ts = 0.4 (--q = 120 1/s)",
        ),
        (["design", "dsmc", "--sliding-poles", "0.5,0.5", "--q", "50"], "--sliding-poles 0.5 is given twice"),
        (["hil", "--port", "70000"], "--port must be between 0 and 65535, got 70000"),
        (["hil", "--host", " "], "--host is empty"),
        (["hil", "--seed", "-1"], "--seed must be between 0 and"),
    ],
)
def test_option_mistakes_are_one_line(argv, fragment, capsys, tmp_path):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and fragment in err, err


@pytest.mark.parametrize("hil", ["127.0.0.1:99999", "127.0.0.1:0", ":5555", "127.0.0.1:", "nohost", "h:abc"])
def test_realtime_hil_addresses(hil, tmp_path, capsys):
    from ehatrack.design.api import design_all
    from ehatrack.spec.files import save_spec

    spec = save_spec(design_all()["PID"], tmp_path / "pid.toml")
    assert main(["realtime", str(spec), "--hil", hil, "--no-pace"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ehatrack: error: --hil") and err.count("\n") == 0, err
