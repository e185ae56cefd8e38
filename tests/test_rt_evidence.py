"""What a run's outputs claim, and what backs each claim (issue 17's leftovers).

* The safe command's confirmation names its evidence: a HIL server's acknowledgement,
  its own watchdog, the in-process plant, or for a DAQ card only its driver's successful
  write, which is never called a confirmation of the valve.
* The run's wake-up lateness is checked against the measurement before the start
  (flagged beyond 1.5x): deadlines sized from the probe assume the machine stayed so.
* The rig file sets the stall limit and the safe ramp's time limit (``[watchdog]
  stall_ms``, ``[safe] ramp_time_s``), within the C declaration's ranges.
* The HIL server holds the CPU-latency request while it serves, as the loop does.

Behaviour only, never latency: CI runs on a loaded, shared machine.
"""

import json
import os

import pytest

from ehatrack.cli import main
from ehatrack.design.api import design_all
from ehatrack.errors import EhatrackError
from ehatrack.experiment.trajectory import point_to_point
from ehatrack.realtime import rigrun
from ehatrack.realtime.executor import CLoop, LatencyProbe, latency_check, parse_io, safe_evidence
from ehatrack.realtime.hil import PlantServer
from ehatrack.realtime.rig import RigConfig, rig_from_dict
from ehatrack.realtime.rigrun import RigRun
from ehatrack.spec.files import save_spec
from ehatrack.twin import TwinPlant

SPECS = design_all()
TRAJ = point_to_point([40.0, 60.0], start=30.0, duration=4.0, transition=1.0, ts=0.005)


def _can_hold_cpu_latency() -> bool:
    """Whether this process may write /dev/cpu_dma_latency (root, usually)."""
    try:
        fd = os.open("/dev/cpu_dma_latency", os.O_WRONLY)
    except OSError:
        return False
    os.close(fd)
    return True


def _probe(p99_us: float) -> LatencyProbe:
    return LatencyProbe(1.0, 1000.0, 1000, p99_us / 2, p99_us, 4 * p99_us, True, True)


# --- what confirmed the safe command ---------------------------------------------------------------


def test_each_confirmation_says_what_it_is_evidence_of():
    assert safe_evidence("server ack") == "acknowledged by the HIL server"
    assert safe_evidence("server watchdog") == "held by the HIL server's own watchdog"
    assert safe_evidence("in-process plant") == "taken by the in-process plant"
    card = safe_evidence("driver write")
    assert card.startswith("written to the DAQ card") and "nothing reads the valve back" in card
    assert "confirm" not in card


def test_a_hil_run_names_the_servers_acknowledgement(tmp_path):
    rig = RigConfig(watchdog_samples=200, read_timeout_ms=4.0)  # a loaded CI machine: not what is tested
    with PlantServer(TwinPlant(seed=2)) as server:
        res = RigRun(SPECS["LQR"], parse_io(f"udp:127.0.0.1:{server.port}"), TRAJ.r[:100], tmp_path, rig=rig).run()
    sc = res.doc["safe_confirmation"]
    assert res.doc["safe_command_confirmed"] is True and sc["confirmed_by"] == "server ack"
    assert sc["evidence"] == "acknowledged by the HIL server" and sc["error"] == ""
    md = (tmp_path / "run.md").read_text()
    assert "yes: acknowledged by the HIL server" in md


def test_a_card_write_is_reported_as_a_write_not_as_a_confirmed_valve(tmp_path, monkeypatch, capsys):
    """The in-process plant standing in for a DAQ card: the driver says its safe() is a card's
    write (what io_comedi.c says), and every output must say no more than that."""
    driver = CLoop._driver

    def as_a_card(self, io, plant, comedi):
        iface = driver(self, io, plant, comedi)
        iface.confirms = b"driver write"
        return iface

    monkeypatch.setattr(CLoop, "_driver", as_a_card)
    spec_file = save_spec(SPECS["PID"], tmp_path / "pid.toml")
    code = main(["run", str(spec_file), "--io", "sim:twin", "--duration", "0.2", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 0
    doc = json.loads((tmp_path / "o" / "run.json").read_text())
    sc = doc["safe_confirmation"]
    assert sc["confirmed_by"] == "driver write" and "nothing reads the valve back" in sc["evidence"]
    assert "safe command 0 V written to the DAQ card (its driver reported success; nothing reads" in err
    assert "confirmed" not in err.split("safe command 0 V", 1)[1].splitlines()[0]
    md = (tmp_path / "o" / "run.md").read_text()
    assert "not read back: written to the DAQ card" in md
    assert "nobody confirmed the valve's position" in md
    assert "written and confirmed" not in md and "confirmed at" not in md


# --- the run's latency against the pre-start measurement ---------------------------------------------


def test_latency_check_flags_a_run_slower_than_its_measurement():
    within = latency_check(_probe(400.0), 590.0)
    assert within == {"probe_p99_us": 400.0, "run_p99_us": 590.0, "exceeded": False, "note": ""}
    flagged = latency_check(_probe(400.0), 700.0)
    assert flagged["exceeded"] is True
    assert "p99 was 700 us, 1.8x the 400 us measured before the start, beyond 1.5x" in flagged["note"]
    assert latency_check(_probe(10.0), 140.0)["exceeded"] is False  # below the 100 us floor: timer jitter
    unmeasured = latency_check(None, 700.0)
    assert unmeasured["exceeded"] is None and "probe" in unmeasured["note"]


def test_every_run_says_how_its_latency_compares(tmp_path, monkeypatch, capsys):
    spec_file = save_spec(SPECS["PID"], tmp_path / "pid.toml")
    monkeypatch.setattr(rigrun, "probe_latency", lambda *a: _probe(1e6))  # a run cannot be 1.5x this
    assert main(["run", str(spec_file), "--io", "sim:twin", "--duration", "0.2", "--out", str(tmp_path / "a")]) == 0
    doc = json.loads((tmp_path / "a" / "run.json").read_text())
    check = doc["latency_check"]
    assert check["exceeded"] is False and check["probe_p99_us"] == 1e6
    assert check["run_p99_us"] == doc["timing"]["lateness_p99_us"]
    assert "busier during the run" not in capsys.readouterr().err

    # a run the machine slowed down: flagged on the console, in the JSON and in the report
    def slowed(probe, run_p99_us):
        return latency_check(probe, 1e7)

    monkeypatch.setattr(rigrun, "latency_check", slowed)
    assert main(["run", str(spec_file), "--io", "sim:twin", "--duration", "0.2", "--out", str(tmp_path / "b")]) == 0
    err = capsys.readouterr().err
    assert "warning: the run's wake-up lateness p99 was 10000000 us" in err and "busier during the run" in err
    doc = json.loads((tmp_path / "b" / "run.json").read_text())
    assert doc["latency_check"]["exceeded"] is True
    assert "Timing: the run's wake-up lateness p99" in (tmp_path / "b" / "run.md").read_text()


# --- the rig file's stall limit and ramp time -----------------------------------------------------------


def test_rig_file_sets_the_stall_limit_and_the_ramp_time(tmp_path):
    rig = rig_from_dict({"watchdog": {"stall_ms": 60.0}, "safe": {"ramp_v_s": 1.0, "ramp_time_s": 0.5}})
    assert rig.stall_ms == 60.0 and rig.safe_ramp_time_s == 0.5
    rr = RigRun(SPECS["PID"], parse_io("udp:127.0.0.1:9"), TRAJ.r[:10], tmp_path, rig=rig)
    assert rr.config["stall_limit"] == pytest.approx(0.06) and rr.config["safe_ramp_time"] == 0.5
    # 0 (the default): the watchdog's samples + 1 periods, made explicit
    rr = RigRun(SPECS["PID"], parse_io("udp:127.0.0.1:9"), TRAJ.r[:10], tmp_path, rig=RigConfig(watchdog_samples=9))
    assert rr.config["stall_limit"] == pytest.approx(0.05) and rr.config["safe_ramp_time"] == 2.0
    # the ramp's time limit is the loop's: a 1 V/s ramp from a command held at the end is cut to 0.5 s
    spec_file = save_spec(SPECS["PID"], tmp_path / "pid.toml")
    rig_file = tmp_path / "rig.toml"
    rig_file.write_text("[safe]\nramp_v_s = 0.001\nramp_time_s = 0.05\n")
    out = tmp_path / "o"
    assert main(["run", str(spec_file), "--io", "sim:twin", "--duration", "0.3", "--rig", str(rig_file),
                 "--out", str(out), "--quiet"]) == 0  # fmt: skip
    doc = json.loads((out / "run.json").read_text())
    safety = doc["safety"]
    assert safety["safe_ramp_time_s"] == 0.05 and safety["safe_ramp"]["samples"] <= 10
    assert safety["stall_checked"] is False  # the in-process plant waits for the loop


@pytest.mark.parametrize(
    ("table", "fragment"),
    [
        ({"watchdog": {"stall_ms": 3_600_000}}, "[watchdog] stall_ms = 3.6e+06 ms is outside the admissible range"),
        ({"watchdog": {"stall_ms": -1}}, "[watchdog] stall_ms = -1 ms is outside the admissible range 0 <= x"),
        ({"safe": {"ramp_time_s": 10}}, "[safe] ramp_time_s = 10 s is outside the admissible range 0.001 <= x <= 2"),
        ({"safe": {"ramp_time_s": 0}}, "[safe] ramp_time_s = 0 s is outside the admissible range"),
    ],
)
def test_stall_and_ramp_limits_that_would_switch_a_check_off_are_refused(table, fragment):
    with pytest.raises(EhatrackError) as err:
        rig_from_dict(table)
    assert fragment in str(err.value)


# --- the HIL server's CPU-latency request -----------------------------------------------------------------


def test_the_hil_server_holds_the_cpu_latency_request(capsys):
    assert main(["hil", "--port", "0", "--duration", "0.3"]) == 0
    err = capsys.readouterr().err
    if _can_hold_cpu_latency():
        assert "held the CPU-latency request" in err
    else:
        assert "could not hold (not root?) the CPU-latency request" in err
