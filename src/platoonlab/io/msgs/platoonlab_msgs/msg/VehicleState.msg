# One vehicle's state: the V2V beacon (vehicle/<i>/state) and the simulated world's
# ground truth (vehicle/<i>/truth). Platform time t is scaled by [runtime] time_scale.
# MODE_* are platoonlab.modes.VehicleMode, name by name (tests/test_modes.py checks it).
uint8 MODE_IDLE=0
uint8 MODE_LEADER=1
uint8 MODE_CACC=2
uint8 MODE_ACC=3
uint8 MODE_STOP=4
uint8 MODE_ESTOP=5
uint8 MODE_FAULT=6      # a non-finite value reached the low-level stage: safe stop, latched
uint8 MODE_STOPPED=7    # a follower at rest held by the no-reverse rule (the law asks u <= 0)
uint16 vehicle        # index i (0 = leader)
uint64 seq            # sender's sequence number, from 1 per process start (boot)
int64 stamp_ns        # send time, wall clock (CLOCK_REALTIME) [ns]
float64 t             # platform time of the state [s]
float64 p             # position of the front bumper [m]
float64 v             # speed [m/s]
float64 a             # acceleration [m/s^2]
float64 u             # commanded acceleration [m/s^2]
float64 gap           # range sensor to the predecessor [m]; NaN when none
uint8 mode            # MODE_*
uint8 lane            # 0: the platoon's lane, 1: the adjacent lane (appended: old bags lack it)
