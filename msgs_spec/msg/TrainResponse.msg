# Response of the train-slab track-bridge interaction model at one model time.
#
# Units are SI (ROS REP 103). Wheel arrays run car by car from the leading car, wheelset by
# wheelset from the front of each car, and per wheelset left then right (left looking along the
# direction of travel): wheel i = 2 * wheelset + side. Forces act on the wheel from the rail:
# P positive pressing the wheel up (compression), Q positive towards the left. Accelerations in
# the line frame (y lateral, z up).

uint8 STATUS_OK=0        # the model is integrating normally on complete input
uint8 STATUS_DEGRADED=1  # the model runs, but on incomplete input (a station silent or flagged)
uint8 STATUS_DIVERGED=2  # the state went non-finite or unbounded; the values are not valid

uint8 CONTACT_TREAD=0    # tread contact only
uint8 CONTACT_FLANGE=1   # tread and flange in contact
uint8 CONTACT_LOST=2     # wheel separated from the rail (P = 0)
uint8 CONTACT_LOST_FLANGE=3  # tread separated (P = 0) with the flange against the rail

std_msgs/Header header                      # stamp: publication time
string train_id                             # train the response belongs to
float64 model_time_s                        # model time (s), clocked by the seismograph samples
float64 train_chainage_m                    # chainage of the leading axle at model_time_s (m)
float64 speed_mps                           # train speed used by the model (m/s)
uint32 n_cars                               # number of cars in the consist
uint32 n_wheelsets                          # number of wheelsets in the consist
float64[] wheel_vertical_force_n            # P per wheel (N), length 2 * n_wheelsets
float64[] wheel_lateral_force_n             # Q per wheel (N), length 2 * n_wheelsets
float64[] wheel_static_load_n               # static P per wheel (N), length 2 * n_wheelsets
uint8[] wheel_contact                       # CONTACT_* per wheel
float64[] wheelset_lateral_force_n          # H per wheelset, track-shifting force (N)
# Evaluated wheel-force channels, processed at every model step before sampling (UIC 518 /
# EN 14363 assessment quantities; tstbi_ros.model.measurement): P and Q low-passed at
# force_lowpass_hz, Q/P with P floored at wheel_load_floor x its static load, 2 m sliding
# means over the distance travelled. *_peak: the extreme since the previous response (largest
# |value|; for the one-sided unloading the largest value).
float64 force_lowpass_hz                    # Butterworth cut-off on P and Q (Hz)
float64 sliding_window_m                    # sliding-mean window (m of track)
float64 wheel_load_floor                    # Q/P floor on P, fraction of the static load
float64[] derailment_factor_2m              # (Q/P)_2m per wheel at model_time_s
float64[] derailment_factor_2m_peak         # max |(Q/P)_2m| per wheel since the last response
float64[] wheel_unloading_lp                # (P_st - P_lp) / P_st per wheel at model_time_s
float64[] wheel_unloading_lp_peak           # its max per wheel since the last response
float64[] wheelset_lateral_force_2m_n       # H_2m per wheelset at model_time_s (N)
float64[] wheelset_lateral_force_2m_peak_n  # max |H_2m| per wheelset since the last response (N)
uint8[] wheel_climbing                      # 1: the wheel's low-passed P was under the floor
                                            # with its flange in contact since the last response
float64[] carbody_accel_lateral_mps2        # car-body lateral acceleration per car (m/s^2)
float64[] carbody_accel_vertical_mps2       # car-body vertical acceleration per car (m/s^2)
float64[] girder_midspan_disp_vertical_m    # girder mid-span vertical displacement per span (m)
float64[] girder_midspan_disp_lateral_m     # girder mid-span lateral displacement per span (m)
float64[] girder_midspan_accel_vertical_mps2  # girder mid-span vertical acceleration (m/s^2)
float64[] girder_midspan_accel_lateral_mps2   # girder mid-span lateral acceleration (m/s^2)
uint8 status                                # one of STATUS_*
string status_detail                        # why the status is not OK (station, NaN, ...)
