"""How nodes talk: rclpy where ROS 2 is installed, else ROS-2-compatible Cyclone DDS."""
