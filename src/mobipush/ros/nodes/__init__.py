"""The nodes of Figure 4.8, each written once against :class:`~mobipush.ros.port.RosPort` (one module per node).

ROS 2: ``mobipush-ros2 NAME --ros-args ...`` (or ``python -m mobipush.ros.ros2 NAME``) runs one;
``mobipush ros-lab --ros 2`` and ``launch/*.launch.py`` start them together. ROS 1 (legacy):
``python -m mobipush.ros.nodes.NAME``, or ``roslaunch`` of the ``mobipush_ros`` package's launch files.
"""

from __future__ import annotations

import importlib

NODES = {
    "sim_bridge": "mobipush.ros.nodes.sim_bridge:SimBridgeNode",
    "state_estimator": "mobipush.ros.nodes.state_estimator:StateEstimatorNode",
    "push_controller": "mobipush.ros.nodes.push_controller:PushControllerNode",
    "corridor_planner": "mobipush.ros.nodes.corridor_planner:CorridorPlannerNode",
    "data_saver": "mobipush.ros.nodes.data_saver:DataSaverNode",
}
"""Node name -> its logic class (``module:Class``)."""


def node_logic(name: str) -> type:
    """The logic class of node ``name`` (one of :data:`NODES`)."""
    if name not in NODES:
        raise KeyError(f"no node {name!r}; the nodes are {', '.join(NODES)}")
    module, _, cls = NODES[name].partition(":")
    return getattr(importlib.import_module(module), cls)
