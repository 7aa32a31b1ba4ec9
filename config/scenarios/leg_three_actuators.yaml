# Issue 12: an exoskeleton leg, three SEAs stepped together (one controller bank, three plants).
name: leg_three_actuators
description: >-
  Hip and knee in position mode, ankle in force mode, each with its own load inertia,
  spring, controller, setpoint and load step; the knee's encoders are noisy.
duration: 4.0
rate: 1000.0
actuators:
  - name: hip
    mode: position
    variant: model_eso
    plant: {I_L: 0.045, k: 0.6}
    controller: {observer_bandwidth: 40.0, control_bandwidth: 20.0,
                 torque_limit: .inf, torque_rate_limit: .inf}
    setpoint: {type: step, time: 0.5, initial: 0.0, final: 0.5}
    load_torque: [{type: step, time: 2.5, initial: 0.0, final: 0.5}]
  - name: knee
    mode: position
    variant: eladrc
    controller: {observer_bandwidth: 40.0, control_bandwidth: 20.0,
                 torque_limit: .inf, torque_rate_limit: .inf}
    setpoint: {type: step, time: 1.0, initial: 0.0, final: -0.8}
    load_torque: [{type: step, time: 3.0, initial: 0.0, final: -0.3}]
    noise_std_deg: [0.05, 0.05]
    seed: 7
  - name: ankle
    mode: force
    variant: split_eso
    plant: {I_L: 0.01, k: 0.8}
    controller: {observer_bandwidth: 40.0, control_bandwidth: 10.0, feedforward_cutoff: 200.0,
                 torque_limit: .inf, torque_rate_limit: .inf}
    setpoint: {type: step, time: 1.5, initial: 0.0, final: 1.0}
    load_torque: [{type: step, time: 2.5, initial: 0.0, final: 0.5}]
