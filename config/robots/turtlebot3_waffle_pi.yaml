# TurtleBot3 Waffle Pi (ROBOTIS e-Manual): LDS LiDAR (3.5 m, frame base_scan), and Jazzy's
# turtlebot3_node takes geometry_msgs/TwistStamped on cmd_vel.
# /**/: in any namespace (deploy.launch.py namespace:=...), as a bare agent_node: is not.
/**/agent_node:
  ros__parameters:
    wheel_radius_m: 0.033
    wheel_separation_m: 0.287
    max_linear_mps: 0.26
    max_angular_radps: 1.82
    cmd_type: 'twist_stamped'
/**/sim_node:
  ros__parameters:
    cmd_type: 'twist_stamped'
