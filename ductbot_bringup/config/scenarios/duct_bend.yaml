# A duct with a 1 m straight, a 90 degree left bend of radius 0.8 m and another straight.
name: duct_bend
description: Duct path (line + 90 deg arc + line), PD-backstepping, slip plant, 20 N brush
duration_s: 80.0
seed: 1
initial_pose: {x_m: -0.02, y_m: 0.05, yaw_rad: 0.0}
plant: {fidelity: slip, parameter_set: default}
brush: {enabled: true, F_p_n: 20.0, arm_period_s: 2.0}
duct: {enabled: true, width_m: 0.8}
# the controller runs on what a real robot has: the duct localizer on wheel odometry, gyro and
# side rangers (docs/sensing.md); metrics stay of the truth. feedback=truth: the paper's setup
feedback: localizer
controller: {type: pd_backstepping, gain_set: product}
# the reference eases the duct's curvature steps with 0.9 m clothoids (a planner's path, 44 mm
# inside the duct centre line at mid-bend; docs/control.md "References"); 0: the exact arc
reference:
  type: duct_path
  speed_mps: 0.05
  transition_m: 0.9
  segments:
    - line: 1.0
    - arc: {radius_m: 0.8, angle_rad: 1.5707963267948966}
    - line: 1.5
