"""An NI-DAQmx card as the I/O of the Python loop (``ehatrack realtime``), for labs with NI hardware on Windows.

On Linux the C loop drives NI multifunction cards through Comedi
(``ehatrack run --io comedi:/dev/comedi0``).  Where only NI-DAQmx exists
(Windows, or a DAQmx-only card), a user plugs the card into the Python loop
with this :class:`~ehatrack.realtime.loop.PlantIO`:

* one analog-input task and one analog-output task, both **hardware-timed
  single point** on the card's sample clock at ``1 / Ts``, so the card, not
  the operating system, sets the sample instants; ``read(k)`` waits for the
  next sample clock (``wait_for_next_sample_clock``) and reads the position,
  ``write(k, u)`` updates the output;
* the card's **hardware watchdog** (``nidaqmx.system.WatchdogTask``) set to
  drive the valve output to the safe command when the program stops feeding
  it (a crash, a hung computer), the part no software loop can do itself.

The module needs the ``nidaqmx`` package and NI-DAQmx drivers; without them
constructing :class:`NidaqPlantIO` raises a one-line error.  No card exists
here, so it is tested only at that boundary (the import and the arguments).
"""

from __future__ import annotations

import math

from ehatrack.errors import EhatrackError
from ehatrack.realtime.loop import PlantIO

__all__ = ["NidaqPlantIO"]


class NidaqPlantIO(PlantIO):
    """Position in, valve command out on an NI-DAQmx card, hardware-timed single point.

    Parameters
    ----------
    ai : str
        Physical analog input of the position sensor, e.g. ``"Dev1/ai0"``.
    ao : str
        Physical analog output to the valve, e.g. ``"Dev1/ao0"``.
    ts : float
        Sample time, s (the card's sample clock runs at ``1 / ts``).
    mm_per_volt, mm_offset : float
        Sensor scaling: ``y = mm_offset + mm_per_volt * volts``.
    safe_command : float
        Valve command of the hardware watchdog's expiry state, V.
    watchdog_timeout : float
        Hardware watchdog timeout, s (``0`` disables it).
    device : str
        The device of the watchdog task, e.g. ``"Dev1"``.
    """

    def __init__(
        self,
        ai: str,
        ao: str,
        ts: float = 0.005,
        mm_per_volt: float = 1.0,
        mm_offset: float = 0.0,
        safe_command: float = 0.0,
        watchdog_timeout: float = 0.05,
        device: str = "Dev1",
    ):
        for name, v in (("ts", ts), ("mm_per_volt", mm_per_volt), ("mm_offset", mm_offset)):
            if not math.isfinite(v):
                raise EhatrackError(f"NidaqPlantIO: {name} must be finite")
        if not ts > 0 or mm_per_volt == 0 or not -10.0 <= safe_command <= 10.0 or watchdog_timeout < 0:
            raise EhatrackError("NidaqPlantIO: ts > 0, mm_per_volt != 0, |safe_command| <= 10 V, timeout >= 0")
        try:
            import nidaqmx
            from nidaqmx.constants import AcquisitionType
        except ImportError:
            raise EhatrackError(
                "NI-DAQmx I/O needs the nidaqmx package and NI's drivers (pip install nidaqmx); "
                "on Linux use `ehatrack run --io comedi:DEVICE`"
            ) from None
        self.ts, self.scale, self.offset = float(ts), float(mm_per_volt), float(mm_offset)
        self.safe_command = float(safe_command)
        self.ai_task = nidaqmx.Task()
        self.ao_task = nidaqmx.Task()
        self.ai_task.ai_channels.add_ai_voltage_chan(ai)
        self.ao_task.ao_channels.add_ao_voltage_chan(ao, min_val=-10.0, max_val=10.0)
        rate = 1.0 / self.ts
        single = AcquisitionType.HW_TIMED_SINGLE_POINT
        self.ai_task.timing.cfg_samp_clk_timing(rate, sample_mode=single)
        self.ao_task.timing.cfg_samp_clk_timing(rate, sample_mode=single)
        self.watchdog = None
        if watchdog_timeout > 0:
            from nidaqmx.constants import WatchdogAOExpirState
            from nidaqmx.system import WatchdogTask
            from nidaqmx.system.watchdog import AOExpirationState

            self.watchdog = WatchdogTask(device, timeout=watchdog_timeout)
            self.watchdog.cfg_watchdog_ao_expir_states(
                [AOExpirationState(ao, self.safe_command, WatchdogAOExpirState.VOLTAGE)]
            )

    def start(self, y0: float) -> float:
        self.ao_task.write(self.safe_command)
        self.ao_task.start()
        self.ai_task.start()
        if self.watchdog is not None:
            self.watchdog.start()
        return self.offset + self.scale * float(self.ai_task.read())

    def read(self, k: int) -> float:
        self.ai_task.wait_for_next_sample_clock()
        return self.offset + self.scale * float(self.ai_task.read())

    def write(self, k: int, u: float) -> None:
        self.ao_task.write(float(u))
        if self.watchdog is not None:
            self.watchdog.reset_timer()  # fed once per sample: a stalled loop lets it expire

    def close(self) -> None:
        try:
            self.ao_task.write(self.safe_command)
        finally:
            for task in (self.watchdog, self.ai_task, self.ao_task):
                if task is not None:
                    task.close()
