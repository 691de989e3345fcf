# Straight line at 0.05 m/s without brushing: the undisturbed baseline.
name: straight_no_brush
description: Straight line at 0.05 m/s, PD-backstepping, slip plant, brush off
duration_s: 30.0
seed: 1
initial_pose: {x_m: -0.02, y_m: 0.05, yaw_rad: 0.0}
plant: {fidelity: slip, parameter_set: default}
brush: {enabled: false}
controller: {type: pd_backstepping}
reference: {type: line, x0_m: 0.0, y0_m: 0.0, yaw_rad: 0.0, speed_mps: 0.05}
