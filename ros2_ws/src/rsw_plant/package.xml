<?xml version="1.0"?>
<package format="3">
  <name>rsw_plant</name>
  <version>0.1.0</version>
  <description>Plant node: switched linear system with plant-side switching.</description>
  <maintainer email="dev@rsw.invalid">rsw developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rsw_msgs</exec_depend>
  <exec_depend>rsw_core</exec_depend>
  <exec_depend>rsw_graph</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
