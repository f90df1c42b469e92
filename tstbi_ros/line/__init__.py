"""A railway line as data: bridges, stations and trains along its chainage, and where each
train meets each bridge (no ROS)."""
