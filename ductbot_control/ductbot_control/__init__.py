"""ductbot_control: the control stack: a ROS-free ``core`` (platform parameters, nominal model,
references, control laws, estimators), the ``ros`` plumbing every node shares (topics, QoS,
parameters, lifecycle, diagnostics), and the control nodes (reference publisher, tracking
controller) with their message conversions."""
