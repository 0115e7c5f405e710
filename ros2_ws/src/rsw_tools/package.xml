<?xml version="1.0"?>
<package format="3">
  <name>rsw_tools</name>
  <version>0.1.0</version>
  <description>Figures and document generators of rsw: plots, gallery, beyond-the-paper and reproduction reports.</description>
  <maintainer email="dev@rsw.invalid">rsw developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rsw_core</exec_depend>
  <exec_depend>rsw_analysis</exec_depend>
  <exec_depend>rsw_bringup</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
