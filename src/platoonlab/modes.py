"""The one set of vehicle modes: simulator results, bags, runtime, GCS and replay.

A vehicle's mode says who or what commands it at a sample (the supervisor's decision), so
the same situation has the same code in a :class:`~platoonlab.sim.SimulationResult`
(``mode``), in every ``platoonlab_msgs`` message (``VehicleState.MODE_*``, the ``mode``
field of ``VehicleState``, ``ControlCommand``, ``Heartbeat`` and ``VehicleStatus``), in
the runtime's supervisor (:class:`~platoonlab.runtime.supervisor.Supervisor`) and on
the GCS page (the member's name). The ``.msg`` constants are checked against this enum,
name by name and value by value (``tests/test_modes.py``); the numba kernels take the
values as module-level ints (compile-time constants).

The values are the ones bags have always carried (``MODE_IDLE = 0`` ... ``MODE_FAULT =
6``), so older bags read the same; :attr:`VehicleMode.STOPPED` (7) came from the
simulator. Changing a value means recompiling the kernels: Numba's disk cache keys on the
kernels' source files, not on this one (delete ``src/platoonlab/sim/__pycache__``).

Which engine produces which modes:

* simulator (native, lockstep, SUMO co-simulation): ``LEADER``, ``CACC``, ``ACC`` and
  ``STOPPED``; a collision is an event (``SimulationResult.collisions``), not a mode;
* runtime: all of them; ``IDLE`` before the scenario clock runs, ``STOP``, ``ESTOP`` and
  ``FAULT`` come from the GCS and the vehicle's own checks, which the simulator has not.

The GCS page also shows :data:`LOST` for a vehicle whose heartbeats stopped: the GCS
decides that, a vehicle never reports it, so it is no member of the enum.
"""

from __future__ import annotations

from enum import IntEnum


class VehicleMode(IntEnum):
    """Who commands a vehicle (one code for every engine, bag and page)."""

    IDLE = 0
    """Runtime, before platform time 0: the scenario clock does not run; no command."""
    LEADER = 1
    """Vehicle 0: follows u_0(t) of ``[[leader.segments]]`` (brake-to-stop applied)."""
    CACC = 2
    """A follower whose neighbours' data is fresh: the ``[controller]`` law."""
    ACC = 3
    """A follower with a stale neighbour (older than ``comms.timeout``) and a range
    reading: the ``[fallback]`` law (ACC by default) on its own speed, gap and gap rate.
    The simulator's "fallback"."""
    STOP = 4
    """Runtime: braking to rest at ``runtime.brake_decel`` (GCS stop, or stale
    neighbours and no range reading)."""
    ESTOP = 5
    """Runtime: the GCS emergency stop, braking at ``runtime.estop_decel`` (latched)."""
    FAULT = 6
    """Runtime: a non-finite value reached the low-level stage; safe stop, latched."""
    STOPPED = 7
    """A follower at rest held by the no-reverse rule (``model.limits``): the
    ``[controller]`` law runs and asks for u <= 0 at zero speed (runtime: estimated speed
    below ``STOPPED_SPEED``). It moves off in ``CACC`` as soon as the law asks for u > 0."""

    @property
    def label(self) -> str:
        """The lower-case name (JSON, events, the runtime backend's snapshot)."""
        return self.name.lower()


LOST = "LOST"
"""The page's name for a vehicle silent for ``runtime.heartbeat_timeout`` (GCS only)."""


def mode_name(code: int) -> str:
    """A mode code -> its page name (``"CACC"``), ``UNKNOWN(n)`` for a code outside the enum."""
    try:
        return VehicleMode(code).name
    except ValueError:
        return f"UNKNOWN({code})"


def mode_label(code: int) -> str:
    """A mode code -> its lower-case name (``"cacc"``), ``unknown(n)`` outside the enum."""
    return mode_name(code).lower()
