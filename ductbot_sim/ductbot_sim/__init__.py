"""ductbot_sim: plant, brush disturbance and duct/ultrasonic models (ROS-free core)."""
