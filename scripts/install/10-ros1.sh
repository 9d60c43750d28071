# ROS 1 peers for tests/tests/ros1_*.rs (sourced by scripts/test; helpers from lib.sh).
# Debian bookworm's ros_comm 1.15.15 (Noetic era): rosmaster, the CLI tools, rospy with the
# message and service classes the tests deserialise with (std_srvs for `rosservice call`),
# rosbag, the tf2 tools, tf_echo, rviz under Xvfb for the drawing test of docs/rviz/serocs.rviz
# (about 33 MB with mesa; the test reads the screen from Xvfb's -fbdir file, so no screenshot tool),
# and actionlib with the trajectory messages for the joint_trajectory_action client test.
apt_need \
    python3-rosmaster python3-roslaunch rosout python3-rostopic python3-rosnode python3-rosparam \
    python3-rosservice python3-rosmsg python3-rosbag python3-rospy python3-genmsg python3-genpy \
    python3-std-msgs python3-geometry-msgs python3-sensor-msgs python3-visualization-msgs \
    python3-tf2-msgs python3-rosgraph-msgs python3-diagnostic-msgs python3-std-srvs \
    ros-std-msgs ros-geometry-msgs ros-sensor-msgs ros-visualization-msgs ros-tf2-msgs \
    ros-rosgraph-msgs ros-diagnostic-msgs ros-std-srvs \
    tf2-tools python3-tf2-ros tf-tools \
    rviz xvfb libgl1-mesa-dri xauth \
    python3-actionlib python3-actionlib-msgs python3-trajectory-msgs ros-actionlib-msgs \
    ros-trajectory-msgs
