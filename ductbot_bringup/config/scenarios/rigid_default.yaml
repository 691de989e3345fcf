# The default scenario on the rigid (no-slip, constrained, Eqs. (1)-(6)) plant fidelity.
name: rigid_default
description: Paper sine path, PD-backstepping, rigid plant, 30 N brush, arm period 2 s
duration_s: 60.0
seed: 1
initial_pose: {x_m: -0.02, y_m: 0.05, yaw_rad: 0.0}
plant: {fidelity: rigid, parameter_set: default, icr_x_m: 0.0}
brush: {enabled: true, F_p_n: 30.0, arm_period_s: 2.0}
controller: {type: pd_backstepping}
reference: {type: paper_sine, v_r_mps: 0.05, amplitude_m: 0.2, f: 1.0}
