# ROS 2 parameters of the real robot (real limit profile of section 5.2.2: 0.3 m/s, 0.3 rad/s): launch/lab.launch.py
# loads this file first, then your own (params:=...). Set the mocap topics and cmd_vel with the launch arguments
# (remaps), the mocap's noise here, and the model trained on your robot's data (Table 5.4: six members, three
# layers; `mobipush import-bag` + `mobipush train --members 6 --layers 3`). Same values as config/real.yaml (ROS 1).
state_estimator:
  ros__parameters:
    autostart: true
    mocap_type: pose                 # pose (PoseStamped) | pose_covariance | odometry: what your mocap driver sends
    rate: 10.0
    stale_after: 0.25
    position_std: 0.002              # your mocap's noise [m] (a calibrated OptiTrack / Vicon: below 0.001);
    angle_std: 0.0087                #   0.002 / 0.5 deg match the simulated lab's sim_bridge below
    outlier_sigma: 8.0
    max_jump: 0.25
push_controller:
  ros__parameters:
    autostart: true
    controller: mppi
    limits: real
    model: default                   # replace with the folder of your real-robot model
    samples: 256
    stale_timeout: 0.25
    threads: "1"
    command_delay: 0.0               # your base's actuation delay [s], measured: the MPPI plans from the state
                                     #   predicted over it and the state's age (docs: "Faults of a real lab")
    estimate_delay: false            # or let the MPPI infer the delay while it pushes
    cmd_vel_stamped: false           # true for a base driven by TwistStamped (nav2 on Jazzy)
data_saver:
  ros__parameters:
    limits: real
    source: robot
    cmd_vel_stamped: false
sim_bridge:                          # only used by the simulated lab with profile real
  ros__parameters:
    limits: real
    pose_noise: [0.002, 0.0087]
    mocap_rate: 120.0
    command_timeout: 0.5
    dropout_rate: 0.0
    dropout_frames: 12
    rate: 1.0
    wait_for: ["push_state:2", "/mocap_node/robot/pose:2", "/mocap_node/object/pose:2", "cmd_vel:2"]
    cmd_vel_stamped: false
