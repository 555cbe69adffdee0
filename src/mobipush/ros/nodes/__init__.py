"""rospy adapters, one module per node: each reads its parameters, wires topics to a plain class of
:mod:`mobipush.ros` and spins. ``python -m mobipush.ros.nodes.NAME`` runs one; ``roslaunch`` starts them
from the launch files of the ``mobipush_ros`` package (:mod:`mobipush.ros.stack`)."""
