<?xml version="1.0"?>
<package format="2">
  <name>mobipush_ros</name>
  <version>0.1.0</version>
  <description>Launch files, parameters and node executables of mobipush (learning-based pushing) for ROS 1.
    The nodes are Python modules of the pip-installed mobipush package (mobipush.ros.nodes); put this folder on
    ROS_PACKAGE_PATH (mobipush ros-sim does) to roslaunch them.</description>
  <maintainer email="mobipush@example.org">mobipush developers</maintainer>
  <license>MIT</license>
  <exec_depend>rospy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rosbag</exec_depend>
</package>
