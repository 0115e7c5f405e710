<?xml version="1.0"?>
<package format="3">
  <name>rsw_cli</name>
  <version>0.1.0</version>
  <description>The rsw command line over the runtime, the analysis and the tools.</description>
  <maintainer email="dev@rsw.invalid">rsw developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rsw_core</exec_depend>
  <exec_depend>rsw_bringup</exec_depend>
  <exec_depend>rsw_analysis</exec_depend>
  <exec_depend>rsw_tools</exec_depend>
  <exec_depend>rsw_bench</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
