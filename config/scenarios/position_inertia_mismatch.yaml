# Paper §5.2, Figs 14-17: the controller's load inertia is doubled.
name: position_inertia_mismatch
description: >-
  Controller load inertia 0.045 kg m^2 (2x the true 0.0225), otherwise position_nominal
  (Figs 14-17). The paper reports that gpio (with f2', f2'') does not converge here.
mode: position
duration: 8.0
rate: 1000.0
controller_model: {I_L: 0.045}
controller: {observer_bandwidth: 40.0, control_bandwidth: 20.0,
             torque_limit: .inf, torque_rate_limit: .inf}
setpoint: {type: step, time: 1.0, initial: 0.0, final: 1.0}
load_torque: [{type: step, time: 5.0, initial: 0.0, final: 1.0}]
controllers: [eladrc, gpio, gpio_steady]
