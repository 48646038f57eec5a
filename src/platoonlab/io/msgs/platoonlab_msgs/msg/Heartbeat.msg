# Liveness of one process (vehicle/<i>/heartbeat), sent every [runtime] heartbeat_period.
uint16 vehicle        # index i
uint64 seq            # sequence number
int64 stamp_ns        # send time, wall clock [ns]
float64 t             # platform time [s]
uint8 mode            # VehicleState.MODE_*
bool started          # the scenario clock runs
bool recording        # the recorder writes a bag
