"""The simulated lab on ROS 2 (for `ros2 launch` on a full ROS 2 Jazzy install, with mobipush installed in its
Python): sim_bridge in place of the Husky and the motion-capture system, and the nodes of the robot.

    ros2 launch sim_lab.launch.py goal:=3,0 seed:=0 exit_when_saved:=true

The nodes, parameters and remaps come from mobipush.ros.launch_plan.sim_lab_plan, the same plan
`mobipush ros-lab --ros 2` and `mobipush ros-sim --ros 2` start (a test keeps them in step).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from mobipush.ros.launch_plan import SIM_LAB_ARGUMENTS, launch_nodes, sim_lab_plan


def nodes(context):
    plan = sim_lab_plan(**{name: LaunchConfiguration(name).perform(context) for name in SIM_LAB_ARGUMENTS})
    return launch_nodes(plan, Node)


def generate_launch_description():
    return LaunchDescription([DeclareLaunchArgument(name, default_value=value)
                              for name, value in SIM_LAB_ARGUMENTS.items()] + [OpaqueFunction(function=nodes)])
