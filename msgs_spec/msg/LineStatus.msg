# Every train of a line in one message (the line monitor's /line/status), a dispatcher's view.

std_msgs/Header header          # stamp: publication time
tstbi_msgs/TrainStatus[] trains # one per train the monitor watches, in its parameter's order
