# One message of the maneuver protocol (vehicle/<i>/maneuver; platoonlab.maneuver.protocol,
# as Plexe's join maneuver, Segata et al. 2014). The leader (vehicle 0) coordinates.
# CODE_* are platoonlab.maneuver.protocol.Code, name by name; KIND_* the [[maneuvers]] kinds.
uint8 KIND_JOIN=0
uint8 KIND_LEAVE=1
uint8 KIND_CUT_IN=2
uint8 CODE_JOIN_REQUEST=1
uint8 CODE_JOIN_ACCEPT=2
uint8 CODE_GAP_OPEN=3
uint8 CODE_IN_POSITION=4
uint8 CODE_MERGE=5
uint8 CODE_MERGED=6
uint8 CODE_LEAVE_REQUEST=7
uint8 CODE_LEAVE_ACCEPT=8
uint8 CODE_LEFT=9
uint8 CODE_GAP_CLOSED=10
uint8 CODE_CUT_IN_DETECTED=11
uint8 CODE_CUT_OUT_DETECTED=12
uint8 CODE_DONE=13
uint64 seq            # sequence number
int64 stamp_ns        # send time, wall clock [ns]
float64 t             # platform time of sending [s]
uint16 maneuver       # index in [[maneuvers]]
uint8 kind            # KIND_*
uint8 code            # CODE_*
uint16 sender         # the sending vehicle (slot) index
int32 receiver        # the receiving vehicle, or -1 for every vehicle
float64 value         # the code's value (CUT_IN_DETECTED: the range [m]); NaN when none
