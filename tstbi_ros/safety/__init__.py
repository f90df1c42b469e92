"""Running safety: indices, their evaluation rules and limits, dynamic reliability, the
advisory policy, the decision loop (``decider``) and the look-ahead. Plain Python over
numpy/scipy; nothing here imports ROS."""
