# TurtleBot 2 (Kobuki): the robot the policies were trained on (deploy.launch.py's default).
# Wheel geometry converts the policy's wheel speeds (rad/s) into a body twist; commands
# beyond the limits are scaled down to them; cmd_type is what the base driver takes.
# /**/: in any namespace (deploy.launch.py namespace:=...), as a bare agent_node: is not.
/**/agent_node:
  ros__parameters:
    wheel_radius_m: 0.035
    wheel_separation_m: 0.23
    max_linear_mps: 0.7      # Kobuki's rated top speed
    max_angular_radps: 3.14  # 180 deg/s
    cmd_type: 'twist'
/**/sim_node:
  ros__parameters:
    cmd_type: 'twist'
