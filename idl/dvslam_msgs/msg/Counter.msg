# A named counter of a service (e.g. rejected_nan, dropped_frames).
string name
uint64 value
