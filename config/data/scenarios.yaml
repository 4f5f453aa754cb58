# Scenarios of the shift scheduler (StartScenario service). Torques in N*m, times in s.
#
# The paper gives each sine test as "amplitude A, bias B"; the locked bench cannot make
# negative torque, so 10 + 50 sin would be impossible. This is the one place that reading
# is set: raised_cosine = B + A (1 - cos 2 pi f t) / 2 (from B up to B + A); sine = B + A sin.
sine_reading: raised_cosine
settle_s: 1.0          # hold at the first reference value before a sine/step/ramp test

scenarios:
  # The paper's ten tracking groups (section 5; RMSE it reports, N*m).
  gear1_group_a: {type: sine, gear: 1, frequency_hz: 1.0, amplitude_nm: 50, bias_nm: 10, duration_s: 4.0, paper_rmse_nm: 3.855}
  gear1_group_b: {type: sine, gear: 1, frequency_hz: 1.5, amplitude_nm: 50, bias_nm: 10, duration_s: 4.0, paper_rmse_nm: 4.54}
  gear1_group_c: {type: sine, gear: 1, frequency_hz: 2.0, amplitude_nm: 40, bias_nm: 30, duration_s: 4.0, paper_rmse_nm: 2.6818}
  gear1_group_d: {type: sine, gear: 1, frequency_hz: 2.5, amplitude_nm: 40, bias_nm: 20, duration_s: 4.0, paper_rmse_nm: 4.9542}
  gear1_group_e: {type: sine, gear: 1, frequency_hz: 2.5, amplitude_nm: 30, bias_nm: 10, duration_s: 4.0, paper_rmse_nm: 3.0481}
  gear1_group_f: {type: sine, gear: 1, frequency_hz: 3.0, amplitude_nm: 50, bias_nm: 20, duration_s: 4.0, paper_rmse_nm: 3.7036}
  gear2_group_a: {type: sine, gear: 2, frequency_hz: 1.0, amplitude_nm: 40, bias_nm: 10, duration_s: 4.0, paper_rmse_nm: 2.0491}
  gear2_group_b: {type: sine, gear: 2, frequency_hz: 1.0, amplitude_nm: 50, bias_nm: 10, duration_s: 4.0, paper_rmse_nm: 1.7599}
  gear2_group_c: {type: sine, gear: 2, frequency_hz: 2.0, amplitude_nm: 40, bias_nm: 20, duration_s: 4.0, paper_rmse_nm: 2.6974}
  gear2_group_d: {type: sine, gear: 2, frequency_hz: 2.5, amplitude_nm: 30, bias_nm: 20, duration_s: 4.0, paper_rmse_nm: 2.3820}
  # Steps and ramps.
  gear1_step: {type: step, gear: 1, start_nm: 20, end_nm: 60, rise_s: 0.02, duration_s: 2.0}
  gear2_step: {type: step, gear: 2, start_nm: 20, end_nm: 60, rise_s: 0.02, duration_s: 2.0}
  gear1_ramp: {type: ramp, gear: 1, start_nm: 20, end_nm: 80, rate_nm_s: 60, duration_s: 2.0}
  # The paper's case 3: upshifts 1 -> 2 under torque control at several torque levels
  # (each group: hold in gear 1, upshift, hold in gear 2, downshift back).
  upshift_series: {type: upshift_series, torques_nm: [30, 45, 60, 75], handover_time_s: 0.3, profile: cosine, hold_s: 1.0}
