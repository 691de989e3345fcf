"""ductbot_sim: the plant simulator: a ROS-free ``core`` (plant dynamics, brush disturbance, duct
and ultrasonic sensors) and the ``platform_sim`` node with its message conversions."""
