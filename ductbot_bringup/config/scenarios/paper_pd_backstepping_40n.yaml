# Paper Fig. 8c: PD-backstepping under a 40 N brush (the paper reports stable tracking).
name: paper_pd_backstepping_40n
description: Paper sine path, PD-backstepping, slip plant, 40 N brush, arm period 2 s
duration_s: 60.0
seed: 1
initial_pose: {x_m: -0.02, y_m: 0.05, yaw_rad: 0.0}
plant: {fidelity: slip, parameter_set: default}
brush: {enabled: true, F_p_n: 40.0, arm_period_s: 2.0}
controller: {type: pd_backstepping, gain_set: paper_read}   # the paper law as read (paper_printed: Eq. 18 as printed)
reference: {type: paper_sine, v_r_mps: 0.05, amplitude_m: 0.2, f: 1.0}
