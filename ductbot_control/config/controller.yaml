# Tracking-controller configuration (ductbot_control.core.controller.make_controller; SI units).
# Named gain sets; a scenario selects one with controller.gain_set (default: gain_set below) and
# may override keys with controller.gains. Reasoning, measurements and paper interpretations:
# docs/control.md ("Gain sets", "Disturbance rejection").
gain_set: product
gain_sets:
  paper_read:                   # Eqs. (16)-(18) as read in docs/control.md, no extension
    backstepping:               # Eqs. (16)-(17)
      k1: 2.0                   # [1/s]   e_x -> v_xc
      k2: 100.0                 # [1/m^2] e_y -> omega_c (times v_r): omega_n = v_r sqrt(k2) = 0.5 rad/s
      k3: 16.0                  # [1/m]   sin(e_yaw) -> omega_c (times v_r): zeta = k3 / (2 sqrt(k2)) = 0.8
      k4: 10.0                  # [1/s]   velocity loop of Eq. (17)
      resistance_velocity: commanded   # R-bar of Eq. (7) at v_c (commanded) or at the measured v
    pd_backstepping:            # Eq. (18'): per-channel P gains = (k1, k2, k3), bumpless switch
      kp: [2.0, 100.0, 16.0]    # P gains on [e_x, e_y, sin e_yaw]
      kd: [0.5, 10.0, 2.0]      # D gains on the low-passed derivatives [-, s/m^2, s/m]
      k4: 10.0                  # [1/s]
      derivative_cutoff_hz: 1.0 # first-order low-pass of the derivative, eta = 1 - exp(-2 pi f_c dt)
      resistance_velocity: commanded
    disturbance: {integral: false, ki_x: 0.0, ki_y: 0.0, integral_band_m: 0.02,
                  creep_observer: false, creep_bandwidth_radps: 2.0,
                  resistance_observer: false, resistance_bandwidth_radps: 5.0,
                  observer_damping: 1.0}
    arm_feedforward: {mode: none}
  paper_printed:                # Eq. (18) as printed: ONE k_p with the channel factors (1, 5, 1/4)
    backstepping:               # Eq. (16) is printed unambiguously: as paper_read
      k1: 2.0
      k2: 100.0
      k3: 16.0
      k4: 10.0
      resistance_velocity: commanded
    pd_backstepping:            # k_p = 20 (5 k_p = k2 of Eq. 16): kp = k_p (1, 5, 1/4)
      kp: [20.0, 100.0, 5.0]
      kd: [0.2, 1.0, 0.05]      # the print's D term k_p (1, 5, 1/4) on the filtered difference = kp dt at 100 Hz
      k4: 10.0
      derivative_cutoff_hz: 1.0
      resistance_velocity: commanded
    disturbance: {integral: false, ki_x: 0.0, ki_y: 0.0, integral_band_m: 0.02,
                  creep_observer: false, creep_bandwidth_radps: 2.0,
                  resistance_observer: false, resistance_bandwidth_radps: 5.0,
                  observer_damping: 1.0}
    arm_feedforward: {mode: none}
  product:                      # Eq. (18') + integral, lateral loop tuned for the creep (docs/control.md)
    backstepping:               # same lateral loop as the PD below (switching stays bumpless)
      k1: 2.0
      k2: 510.0                 # [1/m^2] omega_n = v_r sqrt(k2) = 1.1 rad/s at 0.05 m/s
      k3: 86.0                  # [1/m]   k3/k2 = 0.169 m > 0.11 m, the creep slope (docs/control.md)
      k4: 11.25
      resistance_velocity: commanded
    pd_backstepping:
      kp: [2.0, 510.0, 86.0]    # = (k1, k2, k3) above; a lower kp_phi helps true pose, hurts the localizer
      kd: [0.5, 6.5, 4.7]
      k4: 11.25                 # a much tighter yaw-rate loop (k4 40-140, or an observer) was worse
      derivative_cutoff_hz: 1.2
      resistance_velocity: commanded
    disturbance:                # integral on (e_x, e_y); both observers measured worse: off
      integral: true
      ki_x: 1.0                 # [1/s^2]   s^2 + k1 s + ki_x: zeta = k1 / (2 sqrt(ki_x)) = 1
      ki_y: 131.0               # [1/(m^2 s)] creep-coupled Routh bound 178 (left turns); 200 grows
      integral_band_m: 0.0285   # integrate only while |e| <= 2.85 cm (2.5 cm: localizer worse; 3 cm: settling at T = 1.5 s)
      creep_observer: false     # k3 ICR_x coupling turns it into positive feedback (docs/control.md)
      creep_bandwidth_radps: 2.0
      resistance_observer: false  # tightens the yaw-rate loop: raises rms e_y (docs/control.md)
      resistance_bandwidth_radps: 5.0
      observer_damping: 1.0
      crab: false               # sliding crab beyond the lateral capacity: built, measured, off (docs/control.md "Sliding crab")
    arm_feedforward:            # brush loads from the measured arm state into Eq. (7) (docs/control.md)
      mode: loads               # none | loads | sliding (stick-slip aware: measured worse)
    feedback_overrides:         # per feedback mode (scenario key feedback); others keep the gains above
      truth:                    # noise-free true pose (simulator only): tuned on the robustness draws
                                # with the nominal goals as constraints (docs/control.md "Round 3")
        backstepping: {k2: 601.0, k3: 93.5}   # = kp_y, kp_phi below (switching stays bumpless)
        pd_backstepping: {kp: [2.0, 601.0, 93.5], kd: [0.5, 7.6, 6.5]}
        disturbance: {ki_y: 169.0,      # creep-coupled Routh bound ~220 with k2 = 601, k3 = 93.5
                      error_limit_m: 0.03, error_limit_s: 6.0}  # start-up: the law sees e_x,
                                # e_y within +-3 cm for the first 6 s (docs/control.md "Round 4")
      localizer:                # the duct localizer's estimate: tuned on the robustness draws with the
                                # nominal seeds as a penalty (docs/control.md "Round 5, the localizer's gains")
        backstepping: {k2: 539.2, k3: 98.73, k4: 9.594}   # = kp_y, kp_phi, k4 below (bumpless)
        pd_backstepping: {kp: [2.0, 539.2, 98.73],   # k3/k2 = 0.183 m > 0.11 m, the creep slope
                          kd: [0.5, 6.437, 2.374],   # half the heading D: the estimate's heading noise
                          k4: 9.594, derivative_cutoff_hz: 1.666}  # (the best trials, k4 8.5-8.8, diverged on rigid draws)
        disturbance: {ki_y: 146.0,      # creep-coupled Routh bound 199 at the creep slope 0.11 m
                                        # (181 at 0.12 m): ki_y at 73 % / 81 % of it
                      integral_band_m: 0.03258}  # start-up error limit off (searched: 3 of 171 trials, all worse)
icr_estimator:                  # used when icr_x_mode = estimated; limit_m defaults to L/2
  omega_threshold_radps: 0.05   # update only while |omega| exceeds this
  time_constant_s: 2.0          # low-pass time constant of the estimate
