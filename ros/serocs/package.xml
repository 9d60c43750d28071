<?xml version="1.0"?>
<package format="3">
  <name>serocs</name>
  <version>0.1.0</version>
  <description>
    Launch files for serocs, the safety layer between a lab's planners and a FANUC arm
    (safe set algorithm and convex feasible set planner around a predicted human). The node
    itself is the `serocs` binary, built with cargo from the serocs repository; this package
    only carries the launch file that starts it as a ROS node, an example of its private
    parameters, and the wrapper roslaunch executes.
  </description>
  <maintainer email="dev@serocs.invalid">serocs developers</maintainer>
  <license>MIT</license>
  <license>Apache-2.0</license>

  <buildtool_depend>catkin</buildtool_depend>
  <!-- Only at run time, for the lab's own launch files that include this one. -->
  <exec_depend>roslaunch</exec_depend>
</package>
