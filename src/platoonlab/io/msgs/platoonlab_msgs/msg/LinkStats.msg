# Every incoming link of one receiver (vehicle/<i>/links) and its dropped messages.
uint16 vehicle        # the receiver
uint64 seq            # sequence number
int64 stamp_ns        # send time, wall clock [ns]
float64 t             # platform time [s]
platoonlab_msgs/Link[] links
uint64 forged         # messages whose HMAC did not verify, or over the size cap
uint64 replayed       # messages whose sequence number was not new
uint64 malformed      # messages that did not decode, or whose contents failed validation
