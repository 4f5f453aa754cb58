# Current programs of the excitation node (StartScenario on excitation/start_program).
# Open-loop identification experiments: one clutch driven, the other at zero. Currents in A.
#   random_chirp: random levels held 0.15 s and smoothed, plus a 0.2-4.2 Hz chirp (training)
#   sine: bias_a - amplitude_a cos(2 pi f t) after lead_in_s at bias_a - amplitude_a
#         (held-out tests at the paper's frequencies; no step at the start)
programs:
  gear1_excitation: {type: random_chirp, clutch: 1, duration_s: 20.0, seed: 1}
  gear2_excitation: {type: random_chirp, clutch: 2, duration_s: 20.0, seed: 2}
  gear1_sine_0p5hz: {type: sine, clutch: 1, frequency_hz: 0.5, amplitude_a: 0.6, bias_a: 0.9, lead_in_s: 0.5, duration_s: 4.0}
  gear1_sine_1hz: {type: sine, clutch: 1, frequency_hz: 1.0, amplitude_a: 0.6, bias_a: 0.9, lead_in_s: 0.5, duration_s: 3.0}
  gear1_sine_2hz: {type: sine, clutch: 1, frequency_hz: 2.0, amplitude_a: 0.6, bias_a: 0.9, lead_in_s: 0.5, duration_s: 2.0}
  gear2_sine_1hz: {type: sine, clutch: 2, frequency_hz: 1.0, amplitude_a: 0.6, bias_a: 0.9, lead_in_s: 0.5, duration_s: 3.0}
  gear2_sine_1p5hz: {type: sine, clutch: 2, frequency_hz: 1.5, amplitude_a: 0.6, bias_a: 0.9, lead_in_s: 0.5, duration_s: 2.0}
  gear2_sine_2hz: {type: sine, clutch: 2, frequency_hz: 2.0, amplitude_a: 0.6, bias_a: 0.9, lead_in_s: 0.5, duration_s: 2.0}
  gear2_sine_2p5hz: {type: sine, clutch: 2, frequency_hz: 2.5, amplitude_a: 0.6, bias_a: 0.9, lead_in_s: 0.5, duration_s: 2.0}
