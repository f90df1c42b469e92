# One block of three-component seismograph accelerations from one station.
#
# Units are SI (ROS REP 103). Frame "line": x along the line in the direction of increasing
# chainage, y lateral (to the left when looking along +x), z up. Sample k of the block was
# taken at first_sample_time + k / sample_rate_hz.

uint8 QUALITY_OK=0        # every sample in the block is a valid measurement
uint8 QUALITY_GAP=1       # samples are missing before or inside this block (data were not filled)
uint8 QUALITY_CLIPPED=2   # at least one sample reached the sensor's full scale
uint8 QUALITY_INVALID=3   # at least one sample is NaN/inf or otherwise unusable

std_msgs/Header header              # stamp: publication time; frame_id: "line"
string station_id                   # seismograph station code, unique along the line
float64 chainage_m                  # station position along the line (m)
float64 sample_rate_hz              # samples per second (Hz), > 0
builtin_interfaces/Time first_sample_time  # time of the first sample in this block (record clock)
uint64 first_sample_index           # index of the first sample since the stream began (0-based)
float64[] accel_x                   # acceleration along the line (m/s^2)
float64[] accel_y                   # lateral acceleration (m/s^2)
float64[] accel_z                   # vertical acceleration, up positive (m/s^2)
uint8 quality                       # one of QUALITY_*
string quality_detail               # what was wrong, empty when quality is QUALITY_OK
bool end_of_stream                  # true on the last block the station will send (a live
                                   # feed may end with a block of no samples that only says so)

# Authentication (README "Authenticated data and commands"): the signer's key and counter, and
# an HMAC-SHA256 tag over a canonical encoding of every other field (tstbi_ros.ros.auth). A
# receiver with the key folder verifies all three; without keys the fields are empty and the
# node says it runs unauthenticated.
string auth_key_id                   # the key that signed it, e.g. "station:GM00"; "": unsigned
uint64 auth_counter                  # grows with every message the key signs (replays refused)
uint8[] auth_tag                     # 32 bytes; empty: unsigned
