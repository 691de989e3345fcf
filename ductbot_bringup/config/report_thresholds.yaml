# Pass/fail limits of the report summary (`ductbot analyze`; ductbot_bringup.reports.summary).
# Each limit is a maximum in the unit its key names; `unstable` is the value required; null
# shows the metric without judging it. Override some with `ductbot analyze --thresholds FILE`.
# Our engineering choices for the paper's duct (0.8 m wide, sine reference), not the paper's
# numbers; reasoning in docs/analysis.md ("Summary and thresholds").
rms_e_y_mm: 30.0          # lateral tracking: the brush needs the platform near the path
peak_abs_e_y_mm: 50.0     # worst lateral excursion after the transient
rms_e_x_mm: 10.0
rms_e_yaw_deg: 10.0
settling_time_s: 20.0     # |e - e_ss| inside the settling band (docs/metrics.md)
rms_e_v_r_mmps: 10.0      # 20 % of the paper's 0.05 m/s reference speed
saturation_pct: 5.0       # share of control periods with a clipped torque
wall_contact_pct: 0.0     # any contact with a duct wall fails
max_abs_slip_pct: null    # shown, not judged: slip is the plant's, not the controller's
unstable: false
