"""The ROS graph of ``ductbot run``: scenario -> node parameters, processes, readiness, shutdown."""
