"""PyBullet maze simulator for qrl_nav: world, Gymnasium environment and ROS node."""
