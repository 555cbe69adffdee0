"""The real lab on ROS 2: the state estimator, the push controller and the data saver (config/ros2/real.yaml);
your motion-capture driver and the base's driver run elsewhere (their own launch files).

    ros2 launch lab.launch.py robot_pose:=/vrpn/husky/pose object_pose:=/vrpn/box/pose \
        cmd_vel:=/husky_velocity_controller/cmd_vel params:=my-lab.yaml

Send a goal with RViz's or Foxglove's "2D Goal Pose" (goal_pose, frame world), or
    ros2 topic pub --once /push_goal geometry_msgs/PointStamped '{header: {frame_id: world}, point: {x: 3.0}}'
and watch push_status. The nodes, parameters and remaps come from mobipush.ros.launch_plan.lab_plan.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from mobipush.ros.launch_plan import LAB_ARGUMENTS, lab_plan, launch_nodes


def nodes(context):
    plan = lab_plan(**{name: LaunchConfiguration(name).perform(context) for name in LAB_ARGUMENTS})
    return launch_nodes(plan, Node)


def generate_launch_description():
    return LaunchDescription([DeclareLaunchArgument(name, default_value=value)
                              for name, value in LAB_ARGUMENTS.items()] + [OpaqueFunction(function=nodes)])
