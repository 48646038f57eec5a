# What the controller decided and what the low-level loop applied (vehicle/<i>/cmd).
uint16 vehicle        # index i
uint64 seq            # sequence number
int64 stamp_ns        # send time, wall clock [ns]
float64 t             # platform time [s]
float64 u             # controller output, commanded acceleration [m/s^2]
float64 u_applied     # low-level output after limits and overrides [m/s^2]
float64 v_ref         # speed reference for velocity-commanded robots (Twist) [m/s]
float64 p_est         # fused position estimate [m]
float64 v_est         # fused speed estimate [m/s]
float64 a_est         # fused acceleration estimate [m/s^2]
float64 gap           # measured gap [m]; NaN when lost
float64 spacing_error # gap - (h v + d) [m]; NaN when no gap
uint8 mode            # VehicleState.MODE_*
float64 period        # measured period of this controller tick [s, platform time]
