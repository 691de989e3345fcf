# Defaults of the reference_publisher node (ros2 run ductbot_control reference_publisher).
reference_publisher:
  ros__parameters:
    spec_yaml: "{type: paper_sine, v_r_mps: 0.05, amplitude_m: 0.2, f: 1.0}"  # references.make_reference
    duration_s: 60.0          # horizon of /reference/trajectory and /reference/path
    sample_period_s: 0.1      # spacing of the trajectory samples
    publish_rate_hz: 100.0    # /reference/state: one sample per period, at t = k / rate
    state_trigger: timer      # timer (node clock) | clock (/clock messages: with the simulator)
    required_subscribers:
      state: 0                # start /reference/state once it has this many subscribers
