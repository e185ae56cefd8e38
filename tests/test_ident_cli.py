"""``ehatrack identify``: outputs, JSON document, and bad input (exit 2, one line, no traceback)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import lfilter

from ehatrack.cli import main
from ehatrack.ident import load_model, prbs


def _write(path, n=3000, cols=("t", "u", "y"), seed=0):
    rng = np.random.default_rng(seed)
    u = prbs(n, 1.0, hold=2, seed=seed)
    u = u - u.mean()
    y = lfilter([0, 0.2, 0.1, 0.05], [1, -1.6, 0.89, -0.18], u) + 0.01 * rng.standard_normal(n)
    t = 0.005 * np.arange(n)
    np.savetxt(path, np.c_[t, u, y], delimiter=",", header=",".join(cols), comments="", fmt="%.10g")
    return path


def test_json_document_has_the_promised_keys(tmp_path, capsys):
    p = _write(tmp_path / "d.csv")
    assert main(["identify", str(p), "--method", "oe", "--orders", "3,3,1", "--json", "--out", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    m = doc["model"]
    assert m["a"][0] == 1.0 and len(m["a"]) == 4 and len(m["b"]) == 3 and m["nk"] == 1
    assert m["ts"] == pytest.approx(0.005)
    np.testing.assert_allclose(m["a"], [1, -1.6, 0.89, -0.18], atol=0.01)
    for key in ("fit_simulation", "fit_prediction", "fpe", "loss", "residual_test", "parameters"):
        assert key in doc
    assert doc["fit_simulation"] > 95


def test_out_dir_holds_model_report_and_figures(tmp_path, capsys):
    p = _write(tmp_path / "d.csv", cols=("time", "cmd", "pos"))
    out = tmp_path / "ident"
    rc = main(
        [
            "identify",
            str(p),
            "--method",
            "arx",
            "--orders",
            "3,3,1",
            "--input",
            "cmd",
            "--output",
            "pos",
            "--time",
            "time",
            "--validation",
            "0.3",
            "--out",
            str(out),
            "--format",
            "json",
        ]
    )
    assert rc == 0
    for f in ("model.json", "identification.json", "report.md", "residuals.png", "bode.png", "compare.png"):
        assert (out / f).stat().st_size > 0, f
    text = capsys.readouterr().out
    assert "(simulation" in text and "(one-step prediction)" in text and "validation data" in text
    md = (out / "report.md").read_text()
    assert "FPE" in md and "one-step" in md
    model = load_model(out / "model.json")
    assert model.order == 3
    doc = json.loads((out / "identification.json").read_text())
    assert "validation_fit_simulation" in doc


def test_order_selection_from_the_cli(tmp_path, capsys):
    p = _write(tmp_path / "d.csv")
    argv = ["identify", str(p), "--method", "arx", "--select", "aic", "--na", "1:4", "--nb", "1:4", "--json"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["order_selection"]["criterion"] == "aic"
    assert len(doc["order_selection"]["candidates"]) == 16


BAD = {
    "nan": "t,u,y\n0,1,2\n0.005,nan,3\n0.01,1,4\n",
    "nonuniform": "t,u,y\n"
    + "\n".join(
        f"{t},{i % 2},{i}" for i, t in enumerate([0, 0.005, 0.01, 0.02, 0.025] + [0.03 + 0.005 * k for k in range(40)])
    ),
    "decreasing": "t,u,y\n0,1,2\n0.005,0,3\n0.004,1,4\n0.01,0,1\n",
    "constant": "t,u,y\n" + "\n".join(f"{0.005 * k},1,{k % 3}" for k in range(200)),
    "few": "t,u,y\n" + "\n".join(f"{0.005 * k},{k % 2},{k % 3}" for k in range(10)),
}


@pytest.mark.parametrize(
    "case, extra, msg",
    [
        ("nan", [], "non-finite"),
        ("nonuniform", [], "not uniform"),
        ("decreasing", [], "time must increase"),
        ("constant", [], "constant"),
        ("few", [], "too few samples"),
        ("constant", ["--orders", "3,3"], "orders for ARMAX"),
        ("constant", ["--orders", "3,3,0"], "nk must be at least 1"),
        ("constant", ["--orders", "a,b,c"], "must be integers"),
        ("constant", ["--input", "valve"], "no column 'valve'"),
    ],
)
def test_bad_input_exit_2_one_line(tmp_path, capsys, case, extra, msg):
    p = tmp_path / "bad.csv"
    p.write_text(BAD[case])
    assert main(["identify", str(p), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ehatrack: error:") and msg in err
    assert "\n" not in err and "Traceback" not in err


def test_missing_data_and_both_sources(tmp_path, capsys):
    assert main(["identify"]) == 2
    assert "either a data file or --from-twin" in capsys.readouterr().err
    assert main(["identify", str(tmp_path / "none.csv")]) == 2
    assert "no such data file" in capsys.readouterr().err


def test_subprocess_no_traceback(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text(BAD["nan"])
    r = subprocess.run([sys.executable, "-m", "ehatrack.cli", "identify", str(p)], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


def test_from_twin_end_to_end(tmp_path, capsys):
    out = tmp_path / "twin"
    assert main(["identify", "--from-twin", "--samples", "20000", "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["method"] == "armax" and "fit_closed_loop_simulation" in doc
    assert doc["experiment"]["kp"] == 1.0
    model = load_model(out / "model.toml")
    # an integrator near z = 1, as the bench has
    assert np.min(np.abs(model.poles() - 1.0)) < 0.02


def test_without_out_the_model_goes_to_out_identify_and_the_user_is_told(tmp_path):
    # a newcomer's run of identify (19 s from the twin) used to end in "no model written: give --out DIR"
    p = _write(tmp_path / "d.csv")
    r = subprocess.run(
        [sys.executable, "-m", "ehatrack", "identify", str(p), "--method", "oe"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    out = tmp_path / "out" / "identify"
    assert (out / "model.toml").is_file() and (out / "report.html").is_file()
    assert f"wrote {Path('out/identify/model.toml')} and {Path('out/identify/report.html')}" in r.stderr
    assert "verdict:" in r.stdout


def test_an_out_that_is_a_file_is_refused_before_the_work(tmp_path, capsys):
    (tmp_path / "f").write_text("")
    assert main(["identify", "--from-twin", "--out", str(tmp_path / "f" / "x")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err


def test_box_jenkins_from_the_cli_with_its_verdict(tmp_path, capsys):
    p = _write(tmp_path / "d.csv", n=6000)
    out = tmp_path / "bj"
    rc = main(["identify", str(p), "--method", "bj", "--orders", "3,1,1,3,1", "--validation", "0.3", "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "BJ(3,1,1,3,1)" in text and "D(z^-1)" in text and "verdict: adequate for control design" in text
    doc = json.loads((out / "identification.json").read_text())
    assert doc["method"] == "bj" and doc["assessment"]["adequate_for_control_design"] is True
    assert doc["frequency_response"]["method"] == "welch"
    assert (out / "frequency_response.png").stat().st_size > 0
    md = (out / "report.md").read_text()
    assert "Box–Jenkins" in md and "## Verdict" in md and "D(z⁻¹)" in md
    assert doc["assessment"]["verdict"][1:] in md


@pytest.mark.parametrize(
    "extra, msg",
    [
        (["--band", "30,0.5"], "--band is LOW,HIGH"),
        (["--band", "x"], "--band must be comma-separated"),
        (["--method", "bj", "--orders", "3,3,1"], "orders for BJ are nb,nc,nd,nf,nk"),
    ],
)
def test_bad_options_exit_2(tmp_path, capsys, extra, msg):
    p = _write(tmp_path / "d.csv", n=500)
    assert main(["identify", str(p), *extra]) == 2
    assert msg in capsys.readouterr().err


def test_from_twin_multisine_reports_divergence_not_a_huge_number(capsys, tmp_path):
    """The multisine experiment gives an ARMAX with a pole above 1: its open-loop simulation diverges."""
    assert (
        main(["identify", "--from-twin", "--samples", "20000", "--excitation", "multisine", "--out", str(tmp_path)])
        == 0
    )
    text = capsys.readouterr().out
    for line in text.splitlines():
        if "fit" in line and "%" in line:
            assert "e+" not in line, line
    assert "diverges" in text or "drifts" in text
    assert "verdict:" in text


def test_subspace_from_the_cli_and_as_a_start(tmp_path, capsys):
    p = _write(tmp_path / "d.csv", n=6000)
    out = tmp_path / "n4"
    assert main(["identify", str(p), "--method", "n4sid", "--validation", "0.3", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "N4SID(3, cva)" in text and "singular values" in text and "chosen from the canonical correlations" in text
    assert (out / "singular_values.png").stat().st_size > 0
    doc = json.loads((out / "identification.json").read_text())
    assert doc["subspace"]["order"] == 3 and doc["method"] == "n4sid"
    assert load_model(out / "model.toml").order == 3
    rc = main(["identify", str(p), "--method", "oe", "--start", "n4sid", "--json", "--out", str(tmp_path)])
    assert rc == 0 and json.loads(capsys.readouterr().out)["method"] == "oe"
    assert main(["identify", str(p), "--method", "n4sid", "--orders", "3,3,1"]) == 2
    assert "N, N,nk or auto" in capsys.readouterr().err


@pytest.mark.parametrize(
    "extra, msg",
    [
        (["--kp", "1e11"], "--kp must be above 0 and at most 1e+06 V/mm, got 1e+11"),
        (["--kp", "0"], "--kp must be above 0 and at most 1e+06 V/mm, got 0"),
        (["--kp", "-1"], "--kp must be above 0 and at most 1e+06 V/mm, got -1"),
        (["--kp", "nan"], "--kp must be a finite number (V/mm), got nan"),
        (["--samples", "10"], "--samples must be between 2000 and 10000000, got 10"),
        (["--samples", "100000000"], "--samples must be between 2000 and 10000000, got 100000000"),
        (["--amplitude", "0"], "--amplitude must be above 0 and at most 150 mm, got 0"),
        (["--amplitude", "inf"], "--amplitude must be a finite number (mm), got inf"),
        (["--r0", "-5"], "--r0 must be at least 0 and at most 300 mm, got -5"),
        (["--r0", "299", "--amplitude", "2"], "--r0 299 mm +- --amplitude 2 mm leaves the twin's stroke [0, 300] mm"),
        (["--seed", "-1"], "--seed must be between 0 and 18446744073709551615, got -1"),
        (["--params", "missing.toml"], "no such twin parameter file: missing.toml"),
        (["--params", "bad.toml"], "not a valid TOML file"),
    ],
)
def test_bad_twin_experiment_options_are_named_as_typed(tmp_path, capsys, monkeypatch, extra, msg):
    """Each --from-twin option is refused under its own name with its range, not an internal field (pid.kp)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.toml").write_text("[valve\n")
    assert main(["identify", "--from-twin", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ehatrack: error: ") and msg in err, err
    assert "\n" not in err and "pid." not in err


def test_twin_options_with_a_data_file_are_refused(tmp_path, capsys):
    p = _write(tmp_path / "d.csv", n=500)
    assert main(["identify", str(p), "--kp", "2", "--seed", "3"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "ehatrack: error: --kp, --seed: options of the twin experiment, for --from-twin only"


def test_bad_kp_in_a_real_process_is_one_line():
    r = subprocess.run(
        [sys.executable, "-m", "ehatrack", "identify", "--from-twin", "--kp", "1e11"], capture_output=True, text=True
    )
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr == "ehatrack: error: --kp must be above 0 and at most 1e+06 V/mm, got 1e+11\n"


def test_two_stage_on_too_short_a_record_says_how_many_samples_it_needs(capsys):
    assert main(["identify", "--from-twin", "--samples", "2000", "--cl-method", "two-stage"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]  # after the experiment's progress
    assert err == (
        "ehatrack: error: the two-stage method's first stage (a 200-tap FIR of u = S r) needs at least 2000 "
        "estimation samples, got 1400"
    )


def _run_log(path, n=3000, lost=(), fault_at=None):
    """A log as ``ehatrack run`` streams it (realtime.report.LOG_COLUMNS), ending in its safe write."""
    from ehatrack.realtime.report import LOG_COLUMNS

    rng = np.random.default_rng(3)
    u = prbs(n, 1.0, hold=2, seed=3)
    y = lfilter([0, 0.2, 0.1, 0.05], [1, -1.6, 0.89, -0.18], u) + 0.01 * rng.standard_normal(n)
    rows = np.zeros((n + 1, len(LOG_COLUMNS)))
    rows[:, 0] = np.arange(n + 1)
    rows[:, 1] = 0.005 * np.arange(n + 1)
    rows[:n, 3], rows[:n, 4], rows[:n, 5] = y, u, u
    rows[n, 3], rows[n, 7] = np.nan, 10  # the final safe write: no reading, io 10
    for k in lost:
        rows[k, 3], rows[k, 7] = np.nan, 1  # a reading lost to the deadline
    if fault_at is not None:
        rows[fault_at:, 6] = 1
    np.savetxt(path, rows, delimiter=",", header=",".join(LOG_COLUMNS), comments="", fmt="%.10g")
    return path


def test_a_run_log_is_identified_up_to_its_safe_write(tmp_path, capsys):
    # the five-minute walk's last step: `ehatrack identify out/twin/rt_log.csv` refused the safe write's NaN
    p = _run_log(tmp_path / "rt_log.csv")
    assert main(["identify", str(p), "--method", "oe", "--orders", "3,3,1", "--json", "--out", str(tmp_path)]) == 0
    out, err = capsys.readouterr()
    assert "a real-time run's log: identifying its first 3000 samples" in err
    np.testing.assert_allclose(json.loads(out)["model"]["a"], [1, -1.6, 0.89, -0.18], atol=0.01)
    # rows from a latched fault on are the way to the safe state, not the loop
    p = _run_log(tmp_path / "fault.csv", fault_at=2000)
    assert (
        main(["identify", str(p), "--method", "oe", "--orders", "3,3,1", "--json", "--out", str(tmp_path / "f")]) == 0
    )
    assert "its first 2000 samples" in capsys.readouterr().err


def test_a_run_log_with_lost_readings_is_refused_not_filled_in(tmp_path, capsys):
    p = _run_log(tmp_path / "rt_log.csv", lost=(100, 101, 2500))
    assert main(["identify", str(p), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "3 of the run's 3000 readings were lost" in err and err.count("\n") == 1, err
