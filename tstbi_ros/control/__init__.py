"""Train control emulation: how a train answers speed advisories, and which TrainState
it is believed. No ROS here."""
