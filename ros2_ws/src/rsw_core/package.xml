<?xml version="1.0"?>
<package format="3">
  <name>rsw_core</name>
  <version>0.1.0</version>
  <description>ROS-free core of rsw (imports no rclpy): models, attacks, switching laws, control laws, bounds, LMIs, reference simulator.</description>
  <maintainer email="dev@rsw.invalid">rsw developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
