# Paper §5.1, Figs 6-7: the proposed ADRC against the DOB of ref 22, LPF at 40 rad/s.
name: force_dob_comparison
description: >-
  Proposed ADRC vs DOB (Figs 6-7): Q-filter and P_F Butterworth both at 40 rad/s,
  omega_c 10 rad/s; same load sine and tau_d step as force_nominal.
mode: force
duration: 6.0
rate: 1000.0
controller: {observer_bandwidth: 40.0, control_bandwidth: 10.0, feedforward_cutoff: 40.0,
             q_filter_cutoff: 40.0,
             torque_limit: .inf, torque_rate_limit: .inf}
setpoint: {type: step, time: 3.0, initial: 0.0, final: 1.0}
load_torque: [{type: sine, amplitude: 4.0, frequency: 3.0}]
controllers: [model_eso, dob]
