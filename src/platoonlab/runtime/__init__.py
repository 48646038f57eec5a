"""The experimental platform's runtime: vehicle processes talking over Eclipse Zenoh.

The paper's architecture (fig. ``system_achitecture_diagram``) as real processes: one OS
process per vehicle (:mod:`~platoonlab.runtime.vehicle`, nodes plant, sensors, fusion,
controller, lowlevel, v2v, recorder) and a GCS backend (:mod:`~platoonlab.gcs.backend`),
started and stopped by :mod:`~platoonlab.runtime.launch` (``platoonlab launch``).

Bus
---
Zenoh peers with explicit endpoints (``[runtime] gcs_listen`` / ``vehicle_listen``,
loopback TCP ports picked by launch by default) and multicast scouting off. Every process
listens on its own endpoint and connects to all the others. Key expressions, ``<id>`` =
``[runtime] platoon_id``, ``<i>`` = vehicle index (0 = leader):

=====================================  =====================  ==============================
key expression                         type (platoonlab_msgs) sent by, rate
=====================================  =====================  ==============================
``platoon/<id>/vehicle/<i>/state``     VehicleState           v2v beacon, ``comms.rate``
``platoon/<id>/vehicle/<i>/cmd``       ControlCommand         controller, ``controller.rate``
``platoon/<id>/vehicle/<i>/links``     LinkStats              v2v, 1 Hz (platform time)
``platoon/<id>/vehicle/<i>/heartbeat`` Heartbeat              ``runtime.heartbeat_period``
``platoon/<id>/vehicle/<i>/truth``     VehicleState           sim adapter, ``runtime.truth_rate``
``platoon/<id>/gcs/command``           GcsCommand             GCS, on demand
=====================================  =====================  ==============================

``truth`` is the simulated world (the sim adapter's ground truth, from which the follower's
simulated range sensor measures the gap); a hardware adapter does not send it.

Payload and authentication
--------------------------
The payload is the CDR encoding of the message (rosbags), byte for byte what the recorder
writes into the bag. The Zenoh *attachment* carries the authentication (see
:mod:`~platoonlab.runtime.auth`): ``seq`` (8 bytes, big endian) followed by
``HMAC-SHA256(key, key_expr || 0x00 || seq || payload)`` (32 bytes). A receiver accepts a
message only when the MAC verifies and ``seq`` is larger than every ``seq`` it accepted on
that key expression; forged, replayed and malformed messages are dropped and counted.

Clock
-----
Platform time ``t = (wall - t0) * time_scale`` [s], with ``t0`` sent by the GCS in its
START command; all rates, delays and the leader profile are in platform time, so a
``time_scale`` of 3 runs the whole experiment three times faster than real time.
"""
