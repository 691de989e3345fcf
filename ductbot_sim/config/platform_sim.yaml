# Defaults of the platform_sim node (ros2 run ductbot_sim platform_sim). Platform parameters
# (platform.*) default to the `default` set of ductbot_control/config/platform.yaml and brush
# parameters (brush.*) to ductbot_sim.core.brush.BrushParams; `ductbot run` sets all of them from a
# scenario file. Units are in the names (SI).
platform_sim:
  ros__parameters:
    time_mode: lockstep          # lockstep: advance when the torque answering the last odom arrives
    control_rate_hz: 100.0
    physics_rate_hz: 1000.0
    lockstep_timeout_s: 5.0      # lockstep: wall time to wait for a command, then zero torque
                                 # (long: a loaded 2-core machine can stall a node for 1 s;
                                 # a miss changes the trajectory, so lockstep waits)
    command_timeout_s: 0.2       # realtime watchdog: no valid command for this long -> zero torque;
                                 # also the stale bound: a command stamped this much before now
    command_future_tolerance_s: 0.05  # a command stamped more than this after now: rejected
    command_frame_id: base_link  # a command in another frame: rejected_frame
    seed: 1
    commander_node: ""           # the one node whose /wheel_torques are applied, e.g.
                                 # /tracking_controller (ductbot run sets it); "": any publisher
    command_key_file: ""         # the run's command key (0600): only commands tagged with it are
                                 # applied (ductbot run writes one per run); "": no tags checked
    duration_s: 0.0              # stop stepping at this sim time; 0: run until stopped
    required_subscribers:
      odom: 1                    # start stepping once /odom has this many subscribers
      clock: 0                   # ... /clock this many (nodes on sim time, bringup, recorder)
      diagnostics: 0             # ... /diagnostics this many (bringup, recorder)
      outputs: 0                 # ... and every other output this many (the recorder)
    plant:
      fidelity: slip             # rigid | slip
      icr_x_m: 0.0               # ICR_x of the rigid fidelity
    initial_pose:
      x_m: -0.02
      y_m: 0.05
      yaw_rad: 0.0
    duct:
      enabled: true
      width_m: 0.8
      walls_xy: [-2.0, 0.4, 8.0, 0.4, -2.0, -0.4, 8.0, -0.4]  # segments x0 y0 x1 y1 ... [m]
    sensors:
      ultrasonic_noise_std_m: 0.003
      ultrasonic_dropout_prob: 0.0
      ultrasonic_max_range_m: 2.0
