# Paper §5.2, Figs 18-19: 1.14 deg noise on both angles, observer bandwidth lowered to 20.
name: position_noise
description: >-
  1.14 deg std measurement noise on both angles, omega_o 20 rad/s (Figs 18-19); the proposed
  ADRC estimates f1 and f2 only (model_eso, steady compensation) against ELADRC.
mode: position
duration: 8.0
rate: 1000.0
seed: 1
noise_std_deg: [1.14, 1.14]
controller: {observer_bandwidth: 20.0, control_bandwidth: 20.0,
             torque_limit: .inf, torque_rate_limit: .inf}
setpoint: {type: step, time: 1.0, initial: 0.0, final: 1.0}
load_torque: [{type: step, time: 5.0, initial: 0.0, final: 1.0}]
controllers: [eladrc, model_eso]
