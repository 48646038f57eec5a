"""Maneuvers (issue 18): join, leave and cut-in, coordinated over messages as Plexe's join.

One mechanism for all three: the platoon's slots keep their final order; each vehicle's
law gets effective spacing arrays from its slot weights ``w`` and extra gaps ``e``, its
links are switched on and off by phase, and a command may be overridden. Modules:

- :mod:`~.protocol` -- the messages (:class:`~.protocol.Code`, :class:`~.protocol.ManeuverMessage`);
- :mod:`~.plan` -- :class:`~.plan.ManeuverPlan`: phases, the union topology, initial lanes
  and positions, the intruders;
- :mod:`~.agent` -- :class:`~.agent.VehicleAgent`, one slot's state machines, the same in
  every engine;
- :mod:`~.sensing` and :mod:`~.traffic` -- lane-aware gaps and the intruders of the native
  engine (:mod:`platoonlab.sim.stepped`);
- :mod:`~.phases` -- each phase's sub-platoon analysed (``analyze``'s ``maneuvers`` block);
- :mod:`~.report` -- each maneuver's outcome in a result.

The schema is :mod:`platoonlab.config.maneuvers`.
"""
