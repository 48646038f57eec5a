# A command of the ground control station (gcs/command).
uint8 START=0         # start the scenario; t0_ns is platform time zero
uint8 STOP=1          # brake to a stop
uint8 ESTOP=2         # emergency stop
uint8 RECORD_START=3  # start writing a bag
uint8 RECORD_STOP=4   # close the bag
uint8 SET_GAINS=5     # gains_json replaces controller gains
uint64 seq            # sequence number
int64 stamp_ns        # send time, wall clock [ns]
uint8 command         # one of the constants above
int32 target          # vehicle index, or -1 for every vehicle
int64 t0_ns           # START: wall-clock time of platform time 0 [ns]
string gains_json     # SET_GAINS: {"kp": 0.2, ...}
