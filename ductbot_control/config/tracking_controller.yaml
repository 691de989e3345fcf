# Defaults of the tracking_controller node (ros2 run ductbot_control tracking_controller).
# Gains (gains.*) default to config/controller.yaml and the nominal model (platform.*) to the
# `default` set of config/platform.yaml; `ductbot run` sets them from a scenario file.
tracking_controller:
  ros__parameters:
    controller: pd_backstepping   # pd_backstepping | backstepping; switchable at runtime
    icr_x_mode: fixed             # fixed | estimated (online, from odometry, Eq. 8)
    icr_x_m: 0.0                  # ICR_x of the nominal model in fixed mode
    command_key_file: ""          # the run's command key (0600): each /wheel_torques is numbered
                                  # and tagged with it (ductbot run writes one); "": not signed
    feedback_topic: /odom         # odometry the law runs on (/localizer/odom: the localizer)
    arm_state_topic: /brush/state # measured arm angle, rate, normal force (arm-state feed-forward)
    frame_ids:                    # what the inputs must carry, else rejected_frame
      feedback: odom              # the feedback odometry's header (/localizer/odom: map)
      feedback_child: base_link   # its child frame (the twist's)
      arm_state: base_link        # /brush/state
    arm_state_wait_s: 0.1         # longest wait for the arm sample of an odometry's stamp [s]
    control_rate_hz: 100.0        # expected odometry rate: dt of the first sample
    odom_timeout_s: 0.5           # no odometry for this long -> zero torque, ERROR status
    required_subscribers:         # subscribe /odom only once the outputs have this many matched
      torques: 1                  #   subscribers: the plant (+1 for a recorder)
      errors: 0                   #   a recorder
