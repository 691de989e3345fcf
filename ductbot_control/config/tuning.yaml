# Gain tuning (ductbot tune; docs/sweeps.md "Tuning"). Ranges of the gains of controller.yaml,
# the cost and the Monte-Carlo training distribution. SI units as in controller.yaml.
gains:                        # per controller: gain -> {low, high, log} (a list for a vector gain)
  backstepping:
    k1: {low: 0.2, high: 10.0, log: true}     # [1/s]
    k2: {low: 5.0, high: 800.0, log: true}    # [1/m^2]
    k3: {low: 1.0, high: 300.0, log: true}    # [1/m]
    k4: {low: 1.0, high: 50.0, log: true}     # [1/s]
  pd_backstepping:
    kp:                                       # [1/s, 1/m^2, 1/m]
      - {low: 0.2, high: 10.0, log: true}
      - {low: 5.0, high: 800.0, log: true}
      - {low: 1.0, high: 300.0, log: true}
    kd:                                       # [-, s/m^2, s/m]; 0 allowed, so linear
      - {low: 0.0, high: 3.0, log: false}
      - {low: 0.0, high: 60.0, log: false}
      - {low: 0.0, high: 12.0, log: false}
    k4: {low: 1.0, high: 50.0, log: true}     # [1/s]
objective:                    # per run; the trial's cost is the mean over the training runs
  transient_s: 10.0           # ISE of e_x, e_y counts t >= transient_s
  saturation_weight_m2s: 0.01 # cost per unit saturation_fraction (1 = saturated all the run)
  wall_contact_m2s: 1.0       # cost of a run whose footprint touched a wall
  failure_m2s: 10.0           # cost of a run that diverged, raised or did not validate
training:                     # Monte-Carlo training set, sweep syntax (docs/sweeps.md)
  runs: 8                     # draws per scenario given on the command line
  validation_runs: 8          # held-out draws per scenario (the draws after the training ones)
  random:
    brush.F_p_n: "uniform:20:40"
    brush.arm_period_s: "uniform:1:2"
    plant.overrides.mu_y: "uniform:0.2:0.4"
    plant.overrides.c_rr: "uniform:0.015:0.035"
    plant.overrides.C_s: "uniform:3:7"
    initial_pose.x_m: "uniform:-0.05:0.05"
    initial_pose.y_m: "uniform:-0.05:0.05"
    plant.fidelity: "choice:slip,rigid"
