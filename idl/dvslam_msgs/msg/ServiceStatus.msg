# Health of one service, published at 1 Hz with a DDS liveliness lease.
uint8 STATE_STARTING=0
uint8 STATE_RUNNING=1
uint8 STATE_DEGRADED=2
uint8 STATE_STOPPING=3
uint8 STATE_ERROR=4
builtin_interfaces/Time stamp   # wall clock
string service                  # service instance name
string host
int32 pid
uint8 state
uint64 received                 # samples received
uint64 processed                # samples fully processed
uint64 dropped                  # samples lost or skipped (gaps, overload)
uint64 rejected                 # samples rejected as invalid at the boundary
float64 rate_in_hz
float64 rate_out_hz
float64 latency_ms_p50
float64 latency_ms_p99
float64 cpu_s                   # process CPU time
float64 rss_mb                  # resident set size
string message                  # last notable event
Counter[] counters
