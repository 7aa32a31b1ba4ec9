# Identification in closed loop (issue 10, docs/identification.md): model_eso (with Table 1,
# the wrong model) holds zero spring torque while torque_excitation adds a 20 s Schroeder
# multisine (0.5-100 Hz, 0.05 N m peak) to its output; same plant and noise as
# identify_open_loop. The feedback correlates the torque with the noise: the fit's bias is
# measured in tests/test_core_identify.py and reported in docs/identification.md.
name: identify_closed_loop
description: closed-loop (model_eso, tau_d = 0) with a multisine torque excitation
mode: force
duration: 20.0
rate: 1000.0
seed: 7
plant: {I_M: 7.5e-6, I_L: 0.035, C_M: 8.0e-6, C_L: 0.3, K_L: 0.3, k: 0.8, N: 20.0}
controller_model: {I_M: 5.25e-6, I_L: 0.0225, C_M: 4.5356e-6, C_L: 0.4697, K_L: 0.16, k: 0.48,
                   N: 20.0}
controller:
  torque_limit: 0.2
  torque_excitation: {type: multisine, amplitude: 0.05, f_min: 0.5, f_max: 100.0, lines: 100,
                      period: 20.0, spacing: log}
setpoint: 0.0
noise_std_deg: [0.1, 0.1]
controllers: [model_eso]
