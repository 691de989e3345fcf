"""The offline engine (ROS-free): scenario files, the closed-loop runner, series and metrics."""
