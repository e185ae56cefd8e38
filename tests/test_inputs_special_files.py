"""Only regular files: every loader refuses FIFOs and devices at once, and caps what it reads while reading.

A FIFO with no writer blocks ``open()``; ``/dev/zero`` and ``/dev/urandom``
never end, and ``stat`` says 0 bytes for them.  Each case here used to hang
for more than 20 s, fill memory or say "no such file".
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from ehatrack.cli import main
from ehatrack.errors import EhatrackError
from ehatrack.readfile import read_bytes, read_text

#: A hang shows as this alarm, not as a stuck suite (a refusal takes milliseconds).
HANG_S = 10


@pytest.fixture
def no_hang():
    def expired(signum, frame):
        raise TimeoutError(f"no answer within {HANG_S} s")

    old = signal.signal(signal.SIGALRM, expired)
    signal.alarm(HANG_S)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _loaders():
    from ehatrack.campaign import load_campaign
    from ehatrack.campaign.tune import load_tune
    from ehatrack.experiment.config import load_config
    from ehatrack.experiment.trajectory import from_csv
    from ehatrack.ident.data import load_data
    from ehatrack.ident.modelio import load_model
    from ehatrack.realtime.rig import load_rig
    from ehatrack.spec.files import load_spec
    from ehatrack.twin.params import load_params

    return {
        "spec": (load_spec, ".toml", "spec"),
        "spec-json": (load_spec, ".json", "spec"),
        "config": (load_config, ".toml", "config"),
        "campaign": (load_campaign, ".toml", "campaign"),
        "tune": (load_tune, ".toml", "campaign"),
        "twin": (load_params, ".toml", "twin parameter"),
        "model": (load_model, ".toml", "model"),
        "data-csv": (load_data, ".csv", "data"),
        "data-mat": (load_data, ".mat", "data"),
        "rig": (load_rig, ".toml", "rig"),
        "reference": (lambda p: from_csv(p, ts=0.005), ".csv", "reference"),
    }


LOADERS = sorted(_loaders())


def _special(kind: str, tmp_path: Path, suffix: str) -> tuple[Path, str]:
    """A path with the loader's extension naming a FIFO or a device, and what the message must call it."""
    p = tmp_path / f"special{suffix}"
    if kind == "fifo":
        os.mkfifo(p)
        return p, "is a named pipe (FIFO)"
    p.symlink_to(f"/dev/{kind}")
    return p, "is a character device"


@pytest.mark.parametrize("special", ["fifo", "zero", "urandom"])
@pytest.mark.parametrize("loader", LOADERS)
def test_every_loader_refuses_fifos_and_devices_at_once(loader, special, tmp_path, no_hang):
    load, suffix, what = _loaders()[loader]
    path, words = _special(special, tmp_path, suffix)
    t0 = time.perf_counter()
    with pytest.raises(EhatrackError) as err:
        load(path)
    elapsed = time.perf_counter() - t0
    assert str(err.value) == f"{path}: {words}, not a {what} file"
    assert elapsed < HANG_S


def _spec(tmp_path: Path) -> Path:
    from ehatrack.design.api import design_all
    from ehatrack.spec.files import save_spec

    return save_spec(design_all()["PID"], tmp_path / "pid.toml")


def _run(tmp_path: Path) -> list[str]:
    return ["run", str(_spec(tmp_path)), "--io", "sim:twin", "--out", str(tmp_path / "run")]


COMMANDS = {
    "twin check": lambda p, tmp: ["twin", "check", str(p)],
    "run --rig": lambda p, tmp: [*_run(tmp), "--rig", str(p)],
    "run --twin-params": lambda p, tmp: [*_run(tmp), "--twin-params", str(p)],
    "design --model": lambda p, tmp: ["design", "dsmc", "--model", str(p)],
    "identify": lambda p, tmp: ["identify", str(p)],
    "twin fit": lambda p, tmp: ["twin", "fit", str(p), "--out", str(tmp / "fit")],
    "export": lambda p, tmp: ["export", str(p), "-o", str(tmp / "x.h")],
    "reproduce --config": lambda p, tmp: ["reproduce", "--config", str(p), "--quiet", "--out", str(tmp / "r")],
    "campaign": lambda p, tmp: ["campaign", str(p), "--out", str(tmp / "c"), "--workers", "0"],
}
SUFFIX = {"identify": ".csv", "twin fit": ".csv"}


@pytest.mark.parametrize("special", ["fifo", "zero"])
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_the_command_line_refuses_them_in_one_line(command, special, tmp_path, capsys, no_hang):
    path, words = _special(special, tmp_path, SUFFIX.get(command, ".toml"))
    t0 = time.perf_counter()
    code = main(COMMANDS[command](path, tmp_path))
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"ehatrack: error: {path}: {words}, not a "), err
    assert elapsed < HANG_S


def test_the_cap_holds_while_reading_when_stat_says_nothing(tmp_path):
    # /proc files are regular with st_size 0: only a cap applied while reading stops them
    proc = Path("/proc/self/maps")
    if not proc.exists() or proc.stat().st_size != 0:
        pytest.skip("needs Linux /proc (a regular file whose stat says 0 bytes)")
    assert len(read_bytes(proc, "data", 1 << 24)) > 100
    with pytest.raises(EhatrackError, match=r"maps: larger than 100 bytes: too large for a data file"):
        read_bytes(proc, "data", 100)
    # and a regular file that is too large, read through the same helper by every loader
    big = tmp_path / "big.toml"
    big.write_bytes(b"# " + b"x" * (1 << 20) + b"\n")
    from ehatrack.spec.files import load_spec

    with pytest.raises(EhatrackError, match="too large for a spec file"):
        load_spec(big)


def test_missing_folders_and_unreadable_files_are_named(tmp_path):
    with pytest.raises(EhatrackError) as err:
        read_text(tmp_path / "none.toml", "rig", 100)
    assert str(err.value) == f"no such rig file: {tmp_path / 'none.toml'}"
    with pytest.raises(EhatrackError) as err:
        read_text(tmp_path, "rig", 100)
    assert str(err.value) == f"{tmp_path}: is a folder, not a rig file"
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b"x = '\xe9'\n")
    with pytest.raises(EhatrackError, match="not a UTF-8 text file"):
        read_text(bad, "rig", 100)
    if os.geteuid() != 0:  # root reads anything
        locked = tmp_path / "locked.toml"
        locked.write_text("x = 1\n")
        locked.chmod(0)
        with pytest.raises(EhatrackError, match=r"cannot read the rig file .*Permission denied"):
            read_text(locked, "rig", 100)
