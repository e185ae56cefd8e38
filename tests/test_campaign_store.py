"""A campaign folder has one writer (a lock on --out), and a damaged part file is named and re-run on --resume."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time

import pyarrow.parquet as pq
import pytest

from ehatrack.campaign import load_runs
from ehatrack.campaign.store import DAMAGED_NAME, LOCK_NAME, RUNS_NAME, RunStore
from ehatrack.cli import main
from ehatrack.errors import EhatrackError

SMALL = (
    '[campaign]\nname = "s"\ndraws = 1\n[trajectory]\npoints = [60.0, 110.0]\nstart = 60.0\nduration = 4.0\n'
    'transition = 0.5\n[controllers]\nLQR = { design = "lqr" }\n[grid.supply_bar]\nvalues = [70.0, 80.0, 90.0, 100.0]\n'
)
#: 120 runs of about 15 ms on a quiet machine (the kill tests' campaign): long enough to meet it running.
LONG = (
    '[campaign]\nname = "long"\ndraws = 60\nbatch = 1\n[trajectory]\npoints = [60.0, 110.0, 80.0]\n'
    'start = 60.0\nduration = 60.0\n[controllers]\nDSMC = { design = "dsmc" }\nLQR = { design = "lqr" }\n'
    '[random.mass_kg]\ndist = "uniform"\nlow = 15.0\nhigh = 30.0\n'
)


def _campaign(tmp_path, text=SMALL):
    f = tmp_path / "c.toml"
    f.write_text(text)
    return f


def _cli(f, out, *more):
    return ["campaign", str(f), "--out", str(out), "--workers", "0", *more]


def test_a_second_writer_is_refused_and_told_who_holds_the_folder(tmp_path, capsys):
    f, out = _campaign(tmp_path), tmp_path / "out"
    with RunStore(out):  # a campaign of this process holds the folder
        holder = json.loads((out / LOCK_NAME).read_text())
        assert holder["pid"] == os.getpid() and holder["host"] == socket.gethostname()
        for extra in ((), ("--resume",)):
            assert main(_cli(f, out, *extra)) == 2
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1, err
            assert err[0].startswith(f"ehatrack: error: {out}: another campaign is writing there (pid {os.getpid()} ")
            assert f"on {socket.gethostname()}, started {holder['started']}); wait for it to end" in err[0]
        assert not (out / RUNS_NAME / "part").exists() and not list((out / RUNS_NAME).glob("part-*"))
    # released: the folder is free again, the lock file says nobody holds it
    assert (out / LOCK_NAME).read_text() == ""
    assert main(_cli(f, out, "--json")) == 0
    assert json.loads(capsys.readouterr().out)["done"] == 4


def test_the_lock_of_a_killed_campaign_is_taken_over_and_said_so(tmp_path, capsys):
    out = tmp_path / "out"
    code = (
        f"from ehatrack.campaign.store import RunStore; s = RunStore({str(out)!r}); import os; os.kill(os.getpid(), 9)"
    )
    proc = subprocess.run([sys.executable, "-c", code], timeout=60)
    assert proc.returncode == -signal.SIGKILL
    dead = json.loads((out / LOCK_NAME).read_text())  # its holder line stays; its flock went with it
    with RunStore(out, resume=True) as store:
        assert store.notes == [
            f"took over {LOCK_NAME} from a campaign that is no longer running "
            f"(pid {dead['pid']} on {dead['host']}, started {dead['started']})"
        ]
        assert json.loads((out / LOCK_NAME).read_text())["pid"] == os.getpid()


def _split_into_parts(out, n_first: int) -> list:
    """The compacted store as two parts (``n_first`` rows, the rest), as a campaign writes them."""
    runs = out / RUNS_NAME
    (one,) = list(runs.glob("part-*.parquet"))
    table = pq.read_table(one)
    parts = [runs / "part-00000000000000000001-1-000001.parquet", runs / "part-00000000000000000002-1-000002.parquet"]
    pq.write_table(table.slice(0, n_first), parts[0])
    pq.write_table(table.slice(n_first), parts[1])
    one.unlink()
    return parts


def test_a_damaged_part_is_named_and_resume_runs_its_rows_again(tmp_path, capsys):
    f, out = _campaign(tmp_path), tmp_path / "out"
    assert main(_cli(f, out)) == 0
    capsys.readouterr()
    before = load_runs(out).set_index("run_id")
    good, bad = _split_into_parts(out, 2)
    data = bad.read_bytes()
    bad.write_bytes(data[: len(data) // 2])  # truncated: a full disk, a copy cut short
    # reading the results names the file and says what to do (it said "internal error: ArrowInvalid")
    with pytest.raises(EhatrackError) as err:
        load_runs(out)
    msg = str(err.value)
    assert msg.startswith(f"{RUNS_NAME}/{bad.name}: a damaged part file (") and "--resume" in msg and "\n" not in msg
    assert main(_cli(f, out)) == 2  # not resumed: the folder holds runs
    assert "pass --resume" in capsys.readouterr().err
    # --resume moves it aside (kept, not deleted) and runs exactly its two rows again
    assert main(_cli(f, out, "--resume", "--json")) == 0
    said = capsys.readouterr()
    s = json.loads(said.out)
    assert (s["runs"], s["done"], s["skipped"], s["failed"]) == (4, 2, 2, 0)
    assert f"s: {RUNS_NAME}/{bad.name} is damaged (" in said.err and "its runs run again" in said.err
    kept = out / RUNS_NAME / DAMAGED_NAME / bad.name
    assert kept.read_bytes() == data[: len(data) // 2]
    after = load_runs(out).set_index("run_id")
    assert sorted(after.index) == sorted(before.index)
    metric = next(c for c in before.columns if c.startswith("rmse"))
    assert (after.loc[before.index, metric] == before[metric]).all()  # the same runs, the same numbers
    assert good.exists() is False  # compacted with the re-run rows into one part
    assert len(list((out / RUNS_NAME).glob("part-*.parquet"))) == 1


def test_a_part_that_is_not_parquet_at_all_is_named_too(tmp_path, capsys):
    f, out = _campaign(tmp_path), tmp_path / "out"
    assert main(_cli(f, out)) == 0
    capsys.readouterr()
    (part,) = list((out / RUNS_NAME).glob("part-*.parquet"))
    part.write_bytes(b"")
    assert main(_cli(f, out, "--resume", "--json")) == 0
    said = capsys.readouterr()
    assert json.loads(said.out)["done"] == 4 and f"{part.name} is damaged" in said.err
    assert len(load_runs(out)) == 4


@pytest.mark.slow
def test_two_campaigns_on_one_folder(tmp_path, capsys):
    f, out = _campaign(tmp_path, LONG), tmp_path / "out"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "ehatrack", "campaign", str(f), "--out", str(out), "--workers", "1"]
    first = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not list((out / RUNS_NAME).glob("part-*.parquet")):
            assert first.poll() is None, "the first campaign ended before the second started"
            time.sleep(0.05)
        holder = json.loads((out / LOCK_NAME).read_text())
        assert holder["pid"] == first.pid
        # the second, with or without --resume, is refused while the first runs
        assert main(_cli(f, out, "--resume")) == 2
        err = capsys.readouterr().err
        assert f"another campaign is writing there (pid {first.pid} on {socket.gethostname()}" in err
        assert first.poll() is None, "the second campaign disturbed the first"
        os.killpg(first.pid, signal.SIGKILL)  # the first dies holding the lock
    finally:
        if first.poll() is None:
            os.killpg(first.pid, signal.SIGKILL)
        first.wait(30)
        first.stderr.close()
    stored = len(load_runs(out))
    assert main(_cli(f, out, "--resume", "--json")) == 0
    said = capsys.readouterr()
    assert f"took over {LOCK_NAME} from a campaign that is no longer running (pid {first.pid}" in said.err
    s = json.loads(said.out)
    assert (s["skipped"], s["done"]) == (stored, 120 - stored)
    df = load_runs(out)
    assert len(df) == 120 and df["run_id"].is_unique
