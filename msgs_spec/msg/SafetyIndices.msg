# The running-safety indices of one train at one model time.

std_msgs/Header header          # stamp: publication time
string train_id                 # train the indices belong to
float64 model_time_s            # model time (s) of the TrainResponse they were computed from
string limit_set                # name of the active limit set
tstbi_msgs/SafetyIndex[] indices
bool valid                      # false when the input could not be trusted (see detail)
string detail                   # why the indices are not valid, empty otherwise
uint64 advisory_sequence        # sequence of the SpeedAdvisory in force once the response
                                # these indices come from was decided on
