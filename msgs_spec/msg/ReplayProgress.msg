# How far one node has got in a lockstep replay (tstbi replay --check).
#
# A node in lockstep mode publishes one after every callback it has finished: the messages it
# has taken from each of its input topics and published on each of its output topics. The
# player plays its next input only once every message published on every topic has been taken
# by every node that reads it, so each node sees its inputs in the same order at any speed.

std_msgs/Header header       # stamp: publication time
string node                  # the node's name
string[] inputs              # the topics it reads
uint64[] taken               # messages taken from each input
string[] outputs             # the topics it writes
uint64[] published           # messages published on each output
float64 model_time_s         # the node's model time (s); NaN before its first
