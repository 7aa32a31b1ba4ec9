# Setpoint source (setpoint_node): tau_d [N m] in force mode, load angle [rad] in position mode.
/**:
  ros__parameters:
    profile: "{type: step, time: 3.0, initial: 0.0, final: 1.0}"
    rate: 100.0                 # [Hz] on the node clock (sim time with use_sim_time)
