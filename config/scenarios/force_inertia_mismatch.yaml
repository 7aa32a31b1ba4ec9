# Paper §5.1, Fig 8: robustness, the controller's load inertia is 100x the plant's.
name: force_inertia_mismatch
description: >-
  Load inertia in the controller 2.25 kg m^2 (100x the true 0.0225), P_F at 200 rad/s (Fig 8).
mode: force
duration: 6.0
rate: 1000.0
controller_model: {I_L: 2.25}
controller: {observer_bandwidth: 40.0, control_bandwidth: 10.0, feedforward_cutoff: 200.0,
             torque_limit: .inf, torque_rate_limit: .inf}
setpoint: {type: step, time: 3.0, initial: 0.0, final: 1.0}
load_torque: [{type: sine, amplitude: 4.0, frequency: 3.0}]
controllers: [model_eso, split_eso]
