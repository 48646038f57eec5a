"""Drive real ROS 1 robots (the paper's Ubiquity Magni) from the platoonlab runtime.

::

    vehicle process i  --Zenoh, signed-->  platoonlab-ros1-bridge i  --ROS 1-->  robot i
    (adapter "ros1":        vehicle/<i>/actuate    (watchdog: zero       cmd_vel  (Twist)
     lowlevel 50 Hz,        vehicle/<i>/robot       speed on silence     odom, imu, scan
     fusion, controller)    gcs/command             or e-stop)

Modules, and what each needs:

- :mod:`~platoonlab.ros1.convert`, :mod:`~platoonlab.ros1.watchdog` -- pure, standard
  library only (Python 3.8+): the ROS-side conversions and the safety state machine;
- :mod:`~platoonlab.ros1.world` -- the ROS 1 test world (N robots), a rospy script for the
  robot's own Python; imports nothing of platoonlab;
- :mod:`~platoonlab.ros1.settings` -- the ``[ros1]`` table (pydantic);
- :mod:`~platoonlab.ros1.wire` -- the bridge's bus topics and the ``RobotReading`` message;
- :mod:`~platoonlab.ros1.adapter` -- the ``"ros1"`` hardware adapter (vehicle-process side);
- :mod:`~platoonlab.ros1.bridge` -- the bridge process (``platoonlab-ros1-bridge``);
- :mod:`~platoonlab.ros1.rosenv` -- finds rospy from the project's interpreter;
- :mod:`~platoonlab.ros1.vehicle` -- the runtime's vehicle process with the adapter loaded.

The bridge process imports from platoonlab only ``config``, ``errors``, ``io.msgs``
(rosbags' CDR codec) and ``runtime.{auth, bus, clock, keys, adapter}`` (which pull in
numpy, pydantic, zenoh and ``model.lag``); never numba-compiled code, the simulator or the
analysis. Importing this package imports nothing.
"""

from __future__ import annotations
