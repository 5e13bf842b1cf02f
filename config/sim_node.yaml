# SPDX-License-Identifier: Apache-2.0
# sim_node: the maze world behind topics (see sim_node/node.py for the lockstep protocol).
#   ros2 run qrl_nav sim_node --ros-args --params-file config/sim_node.yaml
# Geometry and range defaults are those of qrl_nav.mdp.kinematics.DiffDrive and
# qrl_nav.mdp.features.FeatureConfig (test/test_launch.py checks they agree).
/**/sim_node:
  ros__parameters:
    maze: '3x3'              # maze name (3x3, 4x4, 5x5) or a maze YAML path
    lockstep: true           # one control period of sim time per command; false: wall-clock rate
    control_period_s: 0.5    # sim time per command (50 physics steps)
    physics_dt_s: 0.01       # Bullet's time step; 0.02 halves the physics' cost
    scan_rays: 360           # LiDAR rays over the full circle, angle_min -pi
    max_range_m: 5.0         # LiDAR range; farther reads +inf
    cmd_type: 'twist'        # 'twist' | 'twist_stamped' on cmd_vel, or 'wheels' on wheel_cmd
    wheel_radius_m: 0.035
    wheel_separation_m: 0.23
    base_radius_m: 0.176
    wheel_speed_min_radps: 0.0
    wheel_speed_max_radps: 10.0
    resend_period_s: 1.0     # lockstep: resend an unanswered observation this often
    cmd_timeout_s: 1.0       # free-running: zero wheels after this long without a command
