# Model specifications for identification (mrfdct_ros.ident.spec.ModelSpec, one per key).
# Channel names are the bench's measurement fields (BenchMeasurement): currents in A,
# torque in N*m. The *_paper specs are the paper's structure (state T; inputs I, dI/dt,
# d2I/dt2; no bias); the *_best specs are the richer structures that fit held-out data best
# in bench/bench_dmdc.py (forward: local models by current level and direction of change;
# inverse: lifted observables with two state delays). Change `structure` to pick another.

gear1_forward_paper:
  gear: 1
  direction: forward
  states: [output_torque_nm]
  state_units: [N*m]
  inputs:
    - {channel: clutch1_current_a, derivatives: [0, 1, 2], unit: A}
  structure: dmdc
  bias: false

gear1_forward_best:
  gear: 1
  direction: forward
  states: [output_torque_nm]
  state_units: [N*m]
  inputs:
    - {channel: clutch1_current_a, derivatives: [0, 1, 2], unit: A}
  structure: local_bank
  bias: true
  local_bank: {schedule_channel: clutch1_current_a, edges: [0.6, 1.2], split_direction: true}
  state_delays: 1
  derivative: {window_s: 0.05}

gear1_inverse_best:
  gear: 1
  direction: inverse
  states: [clutch1_current_a]
  state_units: [A]
  inputs:
    - {channel: output_torque_nm, derivatives: [0, 1, 2], unit: N*m}
  structure: lifted
  bias: true
  state_delays: 2

gear2_forward_paper:
  gear: 2
  direction: forward
  states: [output_torque_nm]
  state_units: [N*m]
  inputs:
    - {channel: clutch2_current_a, derivatives: [0, 1, 2], unit: A}
  structure: dmdc
  bias: false

gear2_forward_best:
  gear: 2
  direction: forward
  states: [output_torque_nm]
  state_units: [N*m]
  inputs:
    - {channel: clutch2_current_a, derivatives: [0, 1, 2], unit: A}
  structure: local_bank
  bias: true
  local_bank: {schedule_channel: clutch2_current_a, edges: [0.6, 1.2], split_direction: true}
  state_delays: 1
  derivative: {window_s: 0.05}

gear2_inverse_best:
  gear: 2
  direction: inverse
  states: [clutch2_current_a]
  state_units: [A]
  inputs:
    - {channel: output_torque_nm, derivatives: [0, 1, 2], unit: N*m}
  structure: lifted
  bias: true
  state_delays: 2

# The paper's inverse structure (state I; inputs T, dT/dt, d2T/dt2; no bias).
gear1_inverse_paper:
  gear: 1
  direction: inverse
  states: [clutch1_current_a]
  state_units: [A]
  inputs:
    - {channel: output_torque_nm, derivatives: [0, 1, 2], unit: N*m}
  structure: dmdc
  bias: false

gear2_inverse_paper:
  gear: 2
  direction: inverse
  states: [clutch2_current_a]
  state_units: [A]
  inputs:
    - {channel: output_torque_nm, derivatives: [0, 1, 2], unit: N*m}
  structure: dmdc
  bias: false

# Local inverse models per torque group (the paper's case 3): one model per band of the
# demanded torque, the band edges halfway between the upshift series' levels 30/45/60/75.
gear1_inverse_local:
  gear: 1
  direction: inverse
  states: [clutch1_current_a]
  state_units: [A]
  inputs:
    - {channel: output_torque_nm, derivatives: [0, 1, 2], unit: N*m}
  structure: local_bank
  bias: true
  local_bank: {schedule_channel: output_torque_nm, edges: [37.5, 52.5, 67.5], split_direction: false}

gear2_inverse_local:
  gear: 2
  direction: inverse
  states: [clutch2_current_a]
  state_units: [A]
  inputs:
    - {channel: output_torque_nm, derivatives: [0, 1, 2], unit: N*m}
  structure: local_bank
  bias: true
  local_bank: {schedule_channel: output_torque_nm, edges: [37.5, 52.5, 67.5], split_direction: false}

# The paper's case 3, upshifts and downshifts (bags/upshift_series): both clutches carry the
# output torque during a handover, so both currents are inputs (gear 0: spans both clutches).
# Forward: lifted observables of both currents, as the best single-clutch inverse.
shift_forward:
  gear: 0
  direction: forward
  states: [output_torque_nm]
  state_units: [N*m]
  inputs:
    - {channel: clutch1_current_a, derivatives: [0, 1, 2], unit: A}
    - {channel: clutch2_current_a, derivatives: [0, 1, 2], unit: A}
  structure: lifted
  bias: true

# Inverse: the torque each clutch is to carry (the scheduler's split of the reference, on
# /bench/torque_reference) to both currents. At a constant demand the shares' rates are
# opposite (T1' = -T2'), so two of the nine regressors repeat others: rank 7.
shift_inverse:
  gear: 0
  direction: inverse
  states: [clutch1_current_a, clutch2_current_a]
  state_units: [A, A]
  inputs:
    - {channel: clutch1_torque_nm, derivatives: [0, 1, 2], unit: N*m}
    - {channel: clutch2_torque_nm, derivatives: [0, 1, 2], unit: N*m}
  fields:
    clutch1_torque_nm: /bench/torque_reference:clutch1_torque_nm
    clutch2_torque_nm: /bench/torque_reference:clutch2_torque_nm
  structure: dmdc
  bias: true
  rank_omega: 7
