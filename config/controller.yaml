# Torque controller (feedforward from the inverse DMDc model + PID). Units are in the names.
/**:
  ros__parameters:
    mode: feedforward_pid         # feedforward_pid, pid or feedforward (switchable at run time)
    enabled: true
    reset_on_enable: false        # false: bumpless enable
    derivative_on: measurement    # or error
    i_max_a: 2.0
    dt_nominal_s: 0.001
    dt_max_s: 0.05
    stale_reference_s: 0.05       # reference older than this (sample clock): zero command
    stale_measurement_s: 1.0      # no measurement for this long (wall): zero command (the
                                  # driver's watchdog is the fast guard)
    wait_for_reference: true      # lockstep: hold a measurement until its reference arrives
    reference_wait_s: 1.0         # longest such wait (wall); shorter lets a busy machine's
                                  # stalls change a lockstep run
    gear1_inverse_model: ''       # model YAML files; the models topic can replace them
    gear2_inverse_model: ''
    # Tuned in closed loop on the simulated bench (bench/bench_control.py).
    gear1:
      kp: 0.012                   # A/(N*m)
      ki: 2.5                     # A/(N*m*s)
      kd: 0.0                     # A*s/(N*m)
      derivative_filter_s: 0.002
      tracking_gain: 0.0          # anti-windup back-calculation, 1/s (0: ki/kp)
    gear2:
      kp: 0.012
      ki: 2.5
      kd: 0.0
      derivative_filter_s: 0.002
      tracking_gain: 0.0
