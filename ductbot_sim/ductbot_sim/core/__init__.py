"""The ROS-free simulator core: plant step, brush loads, duct geometry and sensors."""
