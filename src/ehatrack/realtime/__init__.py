"""Real time: a spec's C controller on the wall clock against hardware or a HIL plant.

Job: run an experiment in real time.  :mod:`.rigrun` runs the C real-time
loop (``ehatrack run``: fail-safe, streamed log, report) through
:mod:`.executor` and the C binding :mod:`.rtlib`, with the rig's own
settings from :mod:`.rig`; :mod:`.hil` serves the twin or a linear plant as
the free-running (or lock-step) HIL server; :mod:`.loop` is the Python loop
of ``ehatrack realtime`` for prototyping an I/O in Python (:mod:`.nidaq`: an
NI-DAQmx one).  Inputs: a spec, an I/O, reference samples; outputs: the
logged run with its timing and faults.

May import: everything below it (:mod:`ehatrack.experiment` and down).
"""

from ehatrack.realtime.executor import CLoop, IoSpec, LoopStats, parse_io
from ehatrack.realtime.hil import PlantServer
from ehatrack.realtime.loop import LocalPlantIO, PlantIO, RealtimeResult, UdpPlantIO, run_realtime
from ehatrack.realtime.rig import RigConfig, load_rig
from ehatrack.realtime.rigrun import RigRun, RunResult

__all__ = [
    "RigRun",
    "RunResult",
    "RigConfig",
    "load_rig",
    "CLoop",
    "IoSpec",
    "LoopStats",
    "parse_io",
    "PlantServer",
    "PlantIO",
    "LocalPlantIO",
    "UdpPlantIO",
    "RealtimeResult",
    "run_realtime",
]
