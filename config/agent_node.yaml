# SPDX-License-Identifier: Apache-2.0
# agent_node: policy inference for a differential-drive robot (see qrl_nav/nodes/agent_node.py).
#   ros2 run qrl_nav agent_node --ros-args --params-file config/agent_node.yaml \
#     -p policy:=<shipped name | policy.pt | run dir | checkpoint.pt | model name>
# On another robot: remap scan, odom and cmd_vel, and give its profile (config/robots/,
# `deploy.launch.py robot:=...`): the wheel values convert the policy's wheel speeds into a
# body twist, the limits bound it. The LiDAR range the features are scaled by is the
# policy's own (5 m: max_range_m in its file, else the default), not the robot's.
# The key /**/agent_node names agent_node in any namespace; a bare agent_node: names only
# /agent_node, and a node under a namespace would silently go without these values.
# policy has no entry here: in rcl's order (a -p joins the first /** entry of the command
# line) an entry here can beat -p policy:=... and run another policy. The same holds for
# the model options feature_scaling ('raw'), circuit_actor_output ('linear'),
# circuit_layer0 ('entangled') and circuit_encoding ('xyz'), which apply to a bare model name only and must match
# trainer_node's, and for accept_policy_weights (false: weights on /policy_weights are
# refused; train.launch.py or -p accept_policy_weights:=true for training).
/**/agent_node:
  ros__parameters:
    lidar_angles_rad: [-0.7853981633974483, 0.0, 0.7853981633974483]  # f1..f3 directions
    wheel_radius_m: 0.035
    wheel_separation_m: 0.23
    wheel_speed_min_radps: 0.0
    wheel_speed_max_radps: 10.0
    cmd_type: 'twist'                # 'twist' | 'twist_stamped'
    rate_hz: 2.0                     # the policy's 0.5 s action; higher: timing it never saw
    lockstep: false                  # true: one command per new scan/odom pair (training)
    watchdog_timeout_s: 0.5          # zero command when scan or odom is older than this
    exploration_noise: 0.0           # Gaussian std (rad/s) added per wheel; training only
    seed: 0                          # seed of the noise (and of fresh model weights)
    threads: 1                       # torch threads
