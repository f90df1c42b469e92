# An on-site earthquake alert raised from one station's stream.
#
# Units are SI (ROS REP 103).

uint8 TRIGGER_P_WAVE=0               # STA/LTA onset detector
uint8 TRIGGER_ACCEL_THRESHOLD=1      # horizontal acceleration reached the configured threshold
uint8 TRIGGER_INTENSITY=2            # JMA instrumental intensity reached the configured value

std_msgs/Header header               # stamp: publication time
string station_id                    # station that raised the alert
float64 chainage_m                   # station chainage (m)
uint8 trigger                        # one of TRIGGER_*
float64 pga_mps2                     # peak horizontal ground acceleration so far (m/s^2)
float64 jma_intensity                # JMA instrumental intensity so far (dimensionless); NaN unknown
builtin_interfaces/Time trigger_time # record time of the sample that fired the trigger

# Authentication (README "Authenticated data and commands"): the signer's key and counter, and
# an HMAC-SHA256 tag over a canonical encoding of every other field (tstbi_ros.ros.auth). A
# receiver with the key folder verifies all three; without keys the fields are empty and the
# node says it runs unauthenticated.
string auth_key_id                   # the key that signed it, e.g. "station:GM00"; "": unsigned
uint64 auth_counter                  # grows with every message the key signs (replays refused)
uint8[] auth_tag                     # 32 bytes; empty: unsigned
