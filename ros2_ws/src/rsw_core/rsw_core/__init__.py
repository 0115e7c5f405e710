"""ROS-free core of rsw: models, attack processes, switching, control laws, bounds, simulator.

Nothing here imports rclpy: the nodes and the reference simulator call the same functions,
so a lockstep graph run and a simulated run of the same seed cannot drift apart.
"""

__version__ = "0.1.0"
