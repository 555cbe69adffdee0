"""The robot side: ROS 1 nodes of thesis Figure 4.8 (design.md section 7) as thin adapters over plain classes.

Plain Python, importable and tested without ROS:

* :mod:`~mobipush.ros.estimator`: motion-capture poses -> :class:`~mobipush.core.PushState` with filtered
  velocities (the preprocessing's UKF in its Kalman form), gaps, outliers and health;
* :mod:`~mobipush.ros.push_loop`: a registered controller behind the watchdog and the episode protocol;
* :mod:`~mobipush.ros.recorder`: states and commands at 10 Hz into the dataset format, episode by episode;
* :mod:`~mobipush.ros.sim_lab`: the MuJoCo world as a lab (commands with a timeout, mocap poses, scans);
* :mod:`~mobipush.ros.codec`: the ``push_state`` message layout;
* :mod:`~mobipush.ros.bags`: ROS 1 / ROS 2 bags into the dataset format (``rosbags``, no ROS install);
* :mod:`~mobipush.ros.stack`: start ``roscore`` and the simulated lab, push once, stop everything.

The rospy adapters are in :mod:`mobipush.ros.nodes` (one file per node); only they import rospy, so a ROS 2
port is one thin file per node over the same classes. Nothing outside this package imports it.
"""
