# Paper §5.1, Figs 9-10: white Gaussian noise of 1.14 deg std on both angles; ADRC vs DOB.
name: force_noise
description: >-
  1.14 deg std measurement noise on both angles (Figs 9-10), the DOB comparison settings.
mode: force
duration: 6.0
rate: 1000.0
seed: 1
noise_std_deg: [1.14, 1.14]
controller: {observer_bandwidth: 40.0, control_bandwidth: 10.0, feedforward_cutoff: 40.0,
             q_filter_cutoff: 40.0,
             torque_limit: .inf, torque_rate_limit: .inf}
setpoint: {type: step, time: 3.0, initial: 0.0, final: 1.0}
load_torque: [{type: sine, amplitude: 4.0, frequency: 3.0}]
controllers: [model_eso, dob]
