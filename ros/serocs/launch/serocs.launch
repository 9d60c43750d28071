<?xml version="1.0"?>
<!--
  serocs as a ROS node. In a catkin workspace (this directory in its src/):
    roslaunch serocs serocs.launch
  or straight from a checkout, with the package on ROS_PACKAGE_PATH:
    ROS_PACKAGE_PATH=$PWD/ros:$ROS_PACKAGE_PATH roslaunch ros/serocs/launch/serocs.launch

  Configuration, lowest precedence first: the serocs defaults, the file `config`, the node's
  private parameters (`params`, or <param>/<rosparam> added inside the <node> below, e.g.
  <param name="ssa/d_min" value="0.2"/> sets ssa.d_min), then the set options
  (set key=value) in `args`, the most explicit.
  Relative paths are relative to the node's working directory, ROS_HOME (~/.ros): give
  absolute ones, e.g. $(find my_lab)/config/serocs.toml.

  Put it in a namespace, rename or remap it as any node:
    <group ns="cell2">
      <remap from="human/right_wrist" to="/skeleton/right_wrist"/>
      <include file="$(find serocs)/launch/serocs.launch"/>
    </group>
-->
<launch>
  <arg name="serocs_bin" default="serocs"
       doc="the serocs executable: a name on PATH or an absolute path"/>
  <arg name="config" default=""
       doc="a serocs TOML configuration file (absolute path; empty: the defaults)"/>
  <arg name="params" default=""
       doc="a YAML file of private parameters (config/serocs.yaml shows the form); empty: none"/>
  <arg name="urdf" default=""
       doc="a URDF file: loaded as robot_description, and serocs uses it (robot.urdf = param)"/>
  <arg name="node_name" default="serocs" doc="the node's name"/>
  <arg name="args" default=""
       doc="more arguments of `serocs run`, e.g. --duration 60 --set human.source=ros"/>

  <param if="$(eval urdf != '')" name="robot_description" textfile="$(arg urdf)"/>

  <node pkg="serocs" type="serocs_node" name="$(arg node_name)" args="$(arg args)"
        output="screen" required="true">
    <env name="SEROCS_BIN" value="$(arg serocs_bin)"/>
    <env name="SEROCS_CONFIG" value="$(arg config)"/>
    <rosparam if="$(eval params != '')" command="load" file="$(arg params)"/>
    <param if="$(eval urdf != '')" name="robot/urdf" value="param"/>
  </node>
</launch>
