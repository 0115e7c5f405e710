"""ROS wiring shared by the rsw nodes: topic names, QoS, parameters and the start gate."""
