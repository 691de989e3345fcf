"""ROS plumbing shared by every ductbot node: topic contract, QoS, declared parameters,
node lifecycle and diagnostics."""
