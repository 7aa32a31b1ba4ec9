# Paper §5.2, Figs 11-13: position control, nominal model.
name: position_nominal
description: >-
  1 rad load-angle step at 1 s, 1 N m step load at 5 s (Figs 11-13); omega_o 40, omega_c 20.
mode: position
duration: 8.0
rate: 1000.0
controller: {observer_bandwidth: 40.0, control_bandwidth: 20.0,
             torque_limit: .inf, torque_rate_limit: .inf}
setpoint: {type: step, time: 1.0, initial: 0.0, final: 1.0}
load_torque: [{type: step, time: 5.0, initial: 0.0, final: 1.0}]
controllers: [eladrc, gpio, gpio_steady]
