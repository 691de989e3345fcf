# Paper Sec. 4.1 baseline: sine reference, PD-backstepping, slip plant, F_p = 30 N, arm period 2 s.
# Schema (every key, unit, default): docs/scenarios.md
name: default
description: Paper sine path, PD-backstepping, slip plant, 30 N brush, arm period 2 s
duration_s: 60.0
seed: 1
control_rate_hz: 100.0
physics_rate_hz: 1000.0
initial_pose: {x_m: -0.02, y_m: 0.05, yaw_rad: 0.0}   # Table 1 (X0, Y0)
plant: {fidelity: slip, parameter_set: default, overrides: {}, icr_x_m: 0.0}
brush: {enabled: true, F_p_n: 30.0, arm_period_s: 2.0, k_s: 10.0, noise_fraction: 0.05}
duct: {enabled: true, width_m: 0.8}
# the controller runs on what a real robot has: the duct localizer on wheel odometry, gyro and
# side rangers (docs/sensing.md); metrics stay of the truth. feedback=truth: the paper's setup
feedback: localizer
sensors: {ultrasonic_noise_std_m: 0.003, ultrasonic_dropout_prob: 0.0, ultrasonic_max_range_m: 2.0}
controller: {type: pd_backstepping, gain_set: product, gains: {}, icr_x_mode: fixed, icr_x_m: 0.0}
reference: {type: paper_sine, v_r_mps: 0.05, amplitude_m: 0.2, f: 1.0}
