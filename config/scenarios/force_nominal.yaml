# Paper §5.1, Figs 3-5: force control, nominal model.
name: force_nominal
description: >-
  Force control with the nominal model (Figs 3-5): 4 sin(3t) N m on the load all the time,
  tau_d steps 0 -> 1 N m at 3 s; P_F Butterworth at 200 rad/s; omega_o 40, omega_c 10 rad/s.
mode: force
duration: 6.0
rate: 1000.0
controller: {observer_bandwidth: 40.0, control_bandwidth: 10.0, feedforward_cutoff: 200.0,
             torque_limit: .inf, torque_rate_limit: .inf}
setpoint: {type: step, time: 3.0, initial: 0.0, final: 1.0}
load_torque: [{type: sine, amplitude: 4.0, frequency: 3.0}]
controllers: [ladrc, model_eso, split_eso, tdc]
