"""The ROS-free numerical core of the control stack: imports and runs without rclpy."""
