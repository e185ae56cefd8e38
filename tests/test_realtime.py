"""The Python real-time loop (``ehatrack realtime``) and the lock-step HIL server: the batch runner's numbers."""

import json
import socket
import subprocess
import sys

import numpy as np
import pytest

from ehatrack.cli import main
from ehatrack.design.api import design_all
from ehatrack.errors import EhatrackError
from ehatrack.experiment.trajectory import point_to_point
from ehatrack.model.discrete import paper_model
from ehatrack.realtime.hil import PlantServer
from ehatrack.realtime.loop import LocalPlantIO, UdpPlantIO, run_realtime
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.runtime.simulate import simulate
from ehatrack.spec.files import save_spec
from ehatrack.twin import TwinPlant

SPECS = design_all()
TRAJ = point_to_point([40.0, 60.0], start=30.0, duration=6.0, transition=1.0, ts=0.005)


def test_lockstep_hil_over_udp_equals_the_batch_runner():
    spec = SPECS["DSMC"]
    ref = TRAJ.r[:300]
    with PlantServer(TwinPlant(seed=5), lockstep=True) as server:
        res = run_realtime(spec, UdpPlantIO(server.host, server.port), ref, pace=True)
    batch = simulate(spec, TwinPlant(seed=5), ref)
    assert np.array_equal(res.y, batch.y) and np.array_equal(res.u, batch.u)
    t = res.timing()
    assert t["compute_mean_us"] > 0 and np.all(res.lateness_us >= 0)


def test_local_io_unpaced_equals_batch_and_keeps_caller_data():
    spec = SPECS["LQR"]
    ref = TRAJ.r.copy()
    res = run_realtime(spec, LocalPlantIO(LinearPlant(paper_model(), noise_std=0.05, seed=2)), ref, pace=False)
    batch = simulate(spec, LinearPlant(paper_model(), noise_std=0.05, seed=2), ref)
    assert np.array_equal(res.u, batch.u)
    assert np.array_equal(ref, TRAJ.r)


def test_missing_plant_server_is_a_clear_error():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    with pytest.raises(EhatrackError, match="no reply"):
        run_realtime(SPECS["PID"], UdpPlantIO("127.0.0.1", port, timeout=0.1), TRAJ.r[:10])
    with pytest.raises(EhatrackError, match="finite"):
        run_realtime(SPECS["PID"], LocalPlantIO(TwinPlant()), np.array([1.0, np.nan]))


def test_realtime_cli_local(tmp_path, capsys):
    spec = save_spec(SPECS["DSMC"], tmp_path / "dsmc.toml")
    assert main(["realtime", str(spec), "--local", "twin", "--duration", "0.5", "--json", "--out", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["samples"] == 100 and doc["timing"]["overruns"] >= 0
    assert (tmp_path / "realtime_log.csv").read_text().startswith("t,r,y,u")
    bad = subprocess.run(
        [sys.executable, "-m", "ehatrack", "realtime", str(spec), "--hil", "nohost"], capture_output=True, text=True
    )
    assert bad.returncode == 2 and "HOST:PORT" in bad.stderr and "Traceback" not in bad.stderr


def test_nidaqmx_io_is_checked_at_its_library_boundary(monkeypatch):
    # No NI card or driver exists here: only the arguments and the missing library are tested.
    from ehatrack.realtime.nidaq import NidaqPlantIO

    with pytest.raises(EhatrackError, match="ts > 0"):
        NidaqPlantIO("Dev1/ai0", "Dev1/ao0", ts=0.0)
    monkeypatch.setitem(sys.modules, "nidaqmx", None)  # import fails as where it is not installed
    with pytest.raises(EhatrackError, match="nidaqmx package"):
        NidaqPlantIO("Dev1/ai0", "Dev1/ao0")
