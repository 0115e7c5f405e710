"""Exit codes of a node process: the contract between rsw_graph.spin and the launcher.

ROS-free so that the launcher (no DDS participant) reads them without importing rclpy.
"""

EXIT_OK = 0
EXIT_ERROR = 1  # a node raised; its last stderr line says `... error in NODE: Type: message`
EXIT_USAGE = 2  # bad parameters (SystemExit from a node's set-up)
EXIT_INTERRUPTED = 130  # stopped by SIGINT/SIGTERM before this process's run was complete
