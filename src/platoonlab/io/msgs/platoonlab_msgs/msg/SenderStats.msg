# What one receiver accepted and dropped from one sender, since the start.
string sender         # principal: "gcs" or "vehicle/<i>"
uint64 accepted       # messages that verified, decoded and passed validation
uint64 forged         # MAC did not verify (or no attachment, or a wrong sender)
uint64 replayed       # not fresh, or (boot, seq) seen before
uint64 malformed      # authentic, but did not decode
uint64 oversize       # payload over the size cap: dropped before the MAC was computed
uint64 invalid        # authentic and decoded, contents implausible (non-finite, jumps, future)
