"""The runtime beyond the PC: the controller chain as a firmware project for a Cortex-M
(:mod:`~ehatrack.deploy.firmware`), its emulated run (:mod:`~ehatrack.deploy.cortex_m`), and
the twin and the controller as FMI co-simulation FMUs (:mod:`~ehatrack.deploy.fmu`).

Everything here is built from the C runtime's own sources (:mod:`~ehatrack.deploy.csources`):
one implementation of each run-time step, compiled for whichever place it runs.
"""
