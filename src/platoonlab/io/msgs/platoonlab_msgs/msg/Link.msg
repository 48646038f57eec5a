# Statistics of one V2V link sender -> receiver, since the start.
uint16 sender         # index of the sending vehicle
uint64 received       # beacons accepted
uint64 lost           # beacons missing in the sequence (gaps in seq) or dropped by netem
float64 loss          # lost / (received + lost) [-]
float64 delay_last    # send-to-receive delay of the newest beacon, wall clock [s]
float64 delay_mean    # mean send-to-receive delay, wall clock [s]
float64 delay_max     # largest send-to-receive delay, wall clock [s]
float64 age           # platform time since the newest beacon was used [s]
bool stale            # age > comms.timeout
