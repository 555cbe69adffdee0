# Parameters of the simulated lab (simulation limit profile, section 5.1.2). Loaded by sim_lab.launch;
# every value can be overridden by a launch argument or a later <param>.
sim_bridge:
  limits: sim
  pose_noise: [0.002, 0.0087]      # mocap noise: position std [m], angle std [rad] (0.5 deg)
  mocap_rate: 120.0                # Hz (rounded to whole 4 ms physics steps: 125 Hz)
  command_timeout: 0.5             # s: the base stops without a fresh cmd_vel, as a Husky does
  dropout_rate: 0.0                # probability per frame that a tracking dropout starts
  dropout_frames: 12
  rate: 1.0                        # simulated seconds per wall-clock second
  wait_for: ["push_state:2", "/mocap_node/robot/pose:2", "/mocap_node/object/pose:2", "cmd_vel:1"]
state_estimator:
  rate: 10.0                       # Hz of push_state
  stale_after: 0.25                # s without a pose: the estimate is flagged stale
  position_std: 0.002
  angle_std: 0.0087
  outlier_sigma: 8.0
  max_jump: 0.25                   # m between two poses: an outlier
push_controller:
  controller: mppi
  limits: sim
  model: default
  samples: 256
  stale_timeout: 0.25              # s: older states get a zero command (design.md section 7)
  threads: 1
data_saver:
  limits: sim
  source: sim-lab
