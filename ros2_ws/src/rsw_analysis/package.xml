<?xml version="1.0"?>
<package format="3">
  <name>rsw_analysis</name>
  <version>0.1.0</version>
  <description>Reading recorded rsw runs: inspection, recovery of truncated files, Monte Carlo studies.</description>
  <maintainer email="dev@rsw.invalid">rsw developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rsw_core</exec_depend>
  <exec_depend>rsw_graph</exec_depend>
  <exec_depend>rsw_msgs</exec_depend>
  <exec_depend>rsw_bringup</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
