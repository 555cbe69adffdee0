# ROS 2 parameters of the simulated lab (simulation limit profile, section 5.1.2): `mobipush ros-sim --ros 2`,
# `mobipush ros-lab --ros 2` and launch/sim_lab.launch.py load this file first; a lab's own file (params:=...)
# and the launcher's arguments come after it and win. Same values as config/sim.yaml (ROS 1).
sim_bridge:
  ros__parameters:
    limits: sim
    pose_noise: [0.002, 0.0087]      # mocap noise: position std [m], angle std [rad] (0.5 deg)
    mocap_rate: 120.0                # Hz (rounded to whole 4 ms physics steps: 125 Hz)
    command_timeout: 0.5             # s: the base stops without a fresh cmd_vel, as a Husky does
    dropout_rate: 0.0                # probability per frame that a tracking dropout starts
    dropout_frames: 12
    rate: 1.0                        # simulated seconds per wall-clock second
    wait_for: ["push_state:2", "/mocap_node/robot/pose:2", "/mocap_node/object/pose:2", "cmd_vel:2"]
    cmd_vel_stamped: false
state_estimator:
  ros__parameters:
    autostart: true                  # configure and activate at start (false: wait for lifecycle transitions)
    mocap_type: pose                 # pose | pose_covariance | odometry
    rate: 10.0                       # Hz of push_state
    stale_after: 0.25                # s without a pose: the estimate is flagged stale
    position_std: 0.002
    angle_std: 0.0087
    outlier_sigma: 8.0
    max_jump: 0.25                   # m between two poses: an outlier
push_controller:
  ros__parameters:
    autostart: true
    controller: mppi
    limits: sim
    model: default
    samples: 256
    stale_timeout: 0.25              # s: older states get a zero command (design.md section 7)
    threads: "1"
    cmd_vel_stamped: false           # true: geometry_msgs/TwistStamped (nav2 on Jazzy)
data_saver:
  ros__parameters:
    limits: sim
    source: sim-lab
    cmd_vel_stamped: false
