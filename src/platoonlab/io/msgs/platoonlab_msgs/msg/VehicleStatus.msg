# Health of one vehicle process (vehicle/<i>/status), every second (platform time).
uint8 ALARM_NONE=0
uint8 ALARM_FAULT=1          # the low-level stage saw a non-finite value: braking, latched
uint8 ALARM_DEADLINE=2       # a loop missed deadlines in the last status period
uint8 ALARM_GAINS_REFUSED=3  # a run-time gain change was refused
uint8 ALARM_INVALID=4        # received messages were dropped in the last status period
uint8 ALARM_SAFETY=5         # the safety supervisor overrode the law in the last status period
uint8 ALARM_GAP_CHECK=6      # the gap check condemned a gap source (radar, V2V) or stopped: latched
uint16 vehicle        # index i
uint64 seq            # sequence number
int64 stamp_ns        # send time, wall clock [ns]
float64 t             # platform time [s]
uint8 mode            # VehicleState.MODE_*
uint8 alarm           # ALARM_* of the most severe condition now (0: none)
string alarm_text     # what the alarm is about, one line ("" when none)
uint64 controller_ticks   # high-level (controller.rate, 10 Hz) ticks since START
uint64 controller_missed  # of which started more than half a period late
uint64 lowlevel_ticks     # low-level (lowlevel.rate, 50 Hz) ticks since START
uint64 lowlevel_missed    # of which started more than half a period late
uint64 gains_accepted     # run-time gain changes applied
uint64 gains_refused      # run-time gain changes refused (reason in alarm_text, events)
platoonlab_msgs/SenderStats[] senders
uint8 lane                # 0: the platoon's lane, 1: the adjacent lane (appended: old bags lack it)
string phase              # the maneuver phase of this vehicle ("" without maneuvers; appended)
