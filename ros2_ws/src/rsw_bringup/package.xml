<?xml version="1.0"?>
<package format="3">
  <name>rsw_bringup</name>
  <version>0.1.0</version>
  <description>The runtime of rsw: launcher, process host and MCAP recorder.</description>
  <maintainer email="dev@rsw.invalid">rsw developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rsw_msgs</exec_depend>
  <exec_depend>rsw_core</exec_depend>
  <exec_depend>rsw_graph</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rsw_plant</exec_depend>
  <exec_depend>rsw_attacker</exec_depend>
  <exec_depend>rsw_controller</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
