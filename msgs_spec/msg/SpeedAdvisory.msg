# The advisory that dispatch and train control act on.
#
# Published reliable and transient-local: a dispatcher that joins late gets the current one.

uint8 PROCEED=0          # no restriction
uint8 CAUTION=1          # proceed, be ready to brake; data degraded or indices rising
uint8 REDUCE_SPEED=2     # brake to target_speed_mps
uint8 STOP=3             # brake to a stop

std_msgs/Header header               # stamp: time the advisory was decided
float64 model_time_s                 # model time (s) of the TrainResponse it was decided on; NaN
                                     # before any response
string train_id                      # train the advisory is for
uint8 level                          # one of PROCEED, CAUTION, REDUCE_SPEED, STOP
float64 target_speed_mps             # speed to brake to (m/s); 0 for STOP; NaN if none
string reason                        # human-readable cause
string[] causes                      # machine-readable causes (index names, trigger names)
uint64 sequence                      # increases by one with every published change
bool latched                         # STOP held until dispatch acknowledges it

# Authentication (README "Authenticated data and commands"): the signer's key and counter, and
# an HMAC-SHA256 tag over a canonical encoding of every other field (tstbi_ros.ros.auth). A
# receiver with the key folder verifies all three; without keys the fields are empty and the
# node says it runs unauthenticated.
string auth_key_id                   # the key that signed it, e.g. "station:GM00"; "": unsigned
uint64 auth_counter                  # grows with every message the key signs (replays refused)
uint8[] auth_tag                     # 32 bytes; empty: unsigned
