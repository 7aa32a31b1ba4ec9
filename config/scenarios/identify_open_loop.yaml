# Identification in open loop (issue 10, docs/identification.md): the open_loop controller
# sends the setpoint as the motor torque, a 20 s Schroeder multisine (0.5-100 Hz, 0.05 N m
# peak), to a plant that differs from Table 1 by 36-88 %, with 0.1 deg noise on both angles.
# Record it (sea_bringup --record), then: sea_identify BAG --out identified.yaml
name: identify_open_loop
description: open-loop multisine excitation of a plant unlike Table 1, for sea_identify
mode: force
duration: 20.0
rate: 1000.0
seed: 7
plant: {I_M: 7.5e-6, I_L: 0.035, C_M: 8.0e-6, C_L: 0.3, K_L: 0.3, k: 0.8, N: 20.0}
controller_model: {I_M: 5.25e-6, I_L: 0.0225, C_M: 4.5356e-6, C_L: 0.4697, K_L: 0.16, k: 0.48,
                   N: 20.0}
controller: {torque_limit: 0.2}
setpoint: {type: multisine, amplitude: 0.05, f_min: 0.5, f_max: 100.0, lines: 100,
           period: 20.0, spacing: log}
noise_std_deg: [0.1, 0.1]
controllers: [open_loop]
