<?xml version="1.0"?>
<package format="3">
  <name>rsw_graph</name>
  <version>0.1.0</version>
  <description>ROS wiring shared by the rsw nodes: topics, QoS, parameters, start gate.</description>
  <maintainer email="dev@rsw.invalid">rsw developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rsw_core</exec_depend>
  <exec_depend>rsw_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-rosbags</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
