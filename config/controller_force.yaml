# Force control (paper section 5.1): setpoint = spring torque tau_d [N m].
/**:
  ros__parameters:
    mode: force
    controller: model_eso       # ladrc | model_eso | split_eso | dob
    rate: 1000.0                # [Hz], equal to the measurement rate with trigger=measurement
    trigger: measurement        # measurement | timer
    observer_bandwidth: 40.0    # omega_o [rad/s]
    control_bandwidth: 10.0     # omega_c [rad/s]
    feedforward_cutoff: 200.0   # P_F Butterworth cutoff [rad/s]
    q_filter_cutoff: 40.0       # dob only [rad/s]
    torque_limit: 1.0           # [N m] finite by default: set your motor's rating
    torque_rate_limit: 100.0    # [N m/s] finite by default
    eso_form: current
    model:                      # the controller's model (Table 1); mismatch = change here
      I_M: 5.25e-6
      I_L: 0.0225
      C_M: 4.5356e-6
      C_L: 0.4697
      K_L: 0.16
      k: 0.48
      N: 20.0
    motor_joint: motor_joint
    load_joint: load_joint
    measurement_timeout: 0.05   # [s wall] then zero torque + ERROR diagnostic
    stamp_tolerance: 0.0        # [s] motor/load stamps of one pair
