# Defaults of the duct_localizer node (ros2 run ductbot_control duct_localizer): the duct EKF
# (ductbot_control.core.localizer) on wheel odometry, a z gyro and side rangers. Filter
# parameters (localizer.*) default to LocalizerParams; `ductbot run` sets the duct map, the
# ranger layout and the initial pose from a scenario file. Units are in the names (SI).
duct_localizer:
  ros__parameters:
    control_rate_hz: 100.0        # expected wheel-odometry rate: dt of the first sample
    use_imu: true                 # gyro rate from /imu; false: the odometry's yaw rate
    topics:
      wheel_odometry: /odom       # nav_msgs/Odometry of the motor driver (frame odom)
      imu: /imu                   # sensor_msgs/Imu (REP 145: angular_velocity.z used)
      estimate: /localizer/odom   # the estimate (frame map), what the controller runs on
    rangers:                      # sensor_msgs/Range on /ultrasonic/<name>, one per name
      names: front_left,rear_left,front_right,rear_right
      mounts_xyyaw: [0.1, 0.115, 1.5707963267948966, -0.1, 0.115, 1.5707963267948966,
                     0.1, -0.115, -1.5707963267948966, -0.1, -0.115, -1.5707963267948966]
      fov_rad: 0.2617993877991494 # cone width of every ranger
      n_rays: 5                   # rays sampling the cone in the range model
      noise_std_m: 0.003          # range noise std of every ranger
    duct_map:
      centreline_xy: [-2.0, 0.0, 8.0, 0.0]  # centre-line vertices x0 y0 x1 y1 ... in map [m]
      width_m: 0.8
    initial_pose:                 # start pose in map (the wheel odometry's origin too)
      x_m: -0.02
      y_m: 0.05
      yaw_rad: 0.0
    frame_ids:                    # what the inputs must carry, else rejected_frame
      odom: odom                  # /odom header (REP 105)
      base: base_link             # /odom child frame (its twist)
      imu: imu_link               # /imu (REP 145)
      ranger: ultrasonic_{name}_link  # /ultrasonic/<name>, {name} the ranger's
    required_subscribers:
      estimate: 1                 # subscribe the inputs once the estimate has this many
                                  # matched subscribers (the controller, +1 for a recorder)
