"""Real time: a spec's C controller on the wall clock against hardware or a HIL plant.

Job: run an experiment in real time — :mod:`.loop` paces the controller
against a plant I/O (UDP to a hardware-in-the-loop server, an in-process
plant, or a DAQ), :mod:`.hil` serves the twin or a linear plant as that
HIL server.  Inputs: a spec, an I/O, reference samples; outputs: the logged
run with its timing.

May import: everything below it (:mod:`ehatrack.experiment` and down).
"""

from ehatrack.realtime.hil import PlantServer
from ehatrack.realtime.loop import LocalPlantIO, PlantIO, RealtimeResult, UdpPlantIO, run_realtime

__all__ = ["PlantIO", "LocalPlantIO", "UdpPlantIO", "RealtimeResult", "run_realtime", "PlantServer"]
