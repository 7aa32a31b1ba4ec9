# Simulated SEA (plant_node). Load with: --ros-args --params-file config/plant.yaml
# Read-only after start except lockstep_timeout, republish_after, startup_timeout (docs/ros.md).
/**:
  ros__parameters:
    timing: lockstep            # lockstep (owns time, publishes /clock) | realtime
    rate: 1000.0                # [Hz] sampling / simulation step 1/rate
    duration: 0.0               # [s] lockstep: stop after this sim time (0 = run forever)
    motor_joint: motor_joint
    load_joint: load_joint
    sea:                        # true plant, paper Table 1
      I_M: 5.25e-6              # [kg m^2]
      I_L: 0.0225               # [kg m^2]
      C_M: 4.5356e-6            # [N m s/rad]
      C_L: 0.4697               # [N m s/rad]
      K_L: 0.16                 # [N m/rad]
      k: 0.48                   # [N m/rad]
      N: 20.0                   # [-]
    # profile specs as YAML/JSON strings: constant|step|sine|piecewise, a list is a sum
    load_torque: "[{type: sine, amplitude: 4.0, frequency: 3.0}]"   # [N m]
    motor_torque: ""            # [N m] none
    noise_std_deg: [0.0, 0.0]   # [deg] on [motor, load]
    seed: 0
    initial_state: [0.0, 0.0, 0.0, 0.0]   # [theta_m, theta_l, omega_m, omega_l]
    lockstep_timeout: 5.0       # [s wall] error if a sample stays unanswered
    republish_after: 0.5        # [s wall] re-publish an unanswered sample once
    startup_timeout: 30.0       # [s wall] wait for the controller to connect
