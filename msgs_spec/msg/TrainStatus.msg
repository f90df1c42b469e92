# One train as the line monitor sees it: its newest advisory and state, and how old they are.
#
# Fail-safe: a train with no advisory yet, without a live advisory writer, or whose advisory
# could not be verified reads level STOP (the reason says why), never PROCEED.

string train_id                 # the train
float64 chainage_m              # leading-axle chainage from its newest TrainState (m); NaN none
float64 speed_mps               # speed from its newest TrainState (m/s); NaN none
uint8 level                     # tstbi_msgs/SpeedAdvisory level in force (STOP when unknown)
float64 target_speed_mps        # the advisory's target (m/s); NaN none
string reason                   # the advisory's reason, or why the monitor reads STOP
uint64 advisory_sequence        # the advisory's sequence number (0 with none)
bool advisory_live              # a live writer of the train's advisory topic is matched
float64 advisory_age_s          # wall time since the advisory in force came (s); NaN none
float64 state_age_s             # wall time since the newest TrainState came (s); NaN none
