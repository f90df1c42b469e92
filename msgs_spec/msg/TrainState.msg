# Kinematic state of one train, as train control reports it.
#
# Units are SI (ROS REP 103). Positions are chainages along the line (m).

int8 DIRECTION_INCREASING=1   # travelling towards increasing chainage
int8 DIRECTION_DECREASING=-1  # travelling towards decreasing chainage

std_msgs/Header header        # stamp: time of the measurement; frame_id: "line"
string train_id               # identifier of the train
float64 chainage_m            # chainage of the leading axle (m)
float64 speed_mps             # speed along the track (m/s), >= 0
float64 accel_mps2            # acceleration along the direction of travel (m/s^2); < 0 braking
int8 direction                # one of DIRECTION_*
float64 model_time_s          # model time (s) of this state: the train node is clocked by the
                              # responses (a receiver checks the kinematics on it); NaN unknown
# The braking this train applies (the what-ifs assume it; NaN unknown):
float64 service_brake_mps2    # REDUCE_SPEED deceleration (m/s^2)
float64 emergency_brake_mps2  # STOP deceleration (m/s^2)
float64 brake_delay_s         # from a change of advisory to the braking it asks for (s)
