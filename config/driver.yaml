# Current/torque driver (mrfdct_ros driver node). Units are in the names.
/**:
  ros__parameters:
    backend: sim                  # sim (plant topics) or udp (bench controller, docs/udp_protocol.md)
    diagnostics_period_s: 1.0
    # safety
    clutch1_max_current_a: 2.0
    clutch2_max_current_a: 2.0
    slew_rate_a_s: 400.0
    watchdog_timeout_s: 0.05      # no command for longer (sample clock): ramp both currents to zero
    lockstep_command_timeout_s: 2.0   # sim lockstep: wall time a step may wait for its command
                                  # before the driver answers it with the safe state itself (long
                                  # enough that a busy machine's stalls do not change a run)
    sim_feedback_timeout_s: 1.5   # sim: no plant sample for this long (wall) while armed: fault
    estop_startup_hold_s: 1.0     # start-up: wait this long (wall) for a latched emergency_stop
                                  # before measuring and commanding (one arriving ends the wait)
    estop_state_max_wait_s: 5.0   # a matched latched e-stop publisher's missing state counts as
                                  # asserted (not latched) for at most this long
    safe_ramp_time_s: 0.1         # from the limit to zero, at most
    tie_up_threshold_a: 0.3       # both clutches above this outside an announced shift: fault
    tie_up_time_s: 0.01
    command_index_window: 1000    # a command answers one of the latest measurements, or is refused
    torque_limit_nm: 199.0        # sensor range: beyond it the reading is implausible
    current_plausible_a: 3.0
    feedback_timeout_s: 0.05      # udp: no feedback for longer: fault
    # calibration: measured = gain * raw + offset
    current_gain: 1.0
    current_offset_a: 0.0
    torque_gain: 1.0
    torque_offset_nm: 0.0
    # udp backend
    bench_address: 127.0.0.1
    bench_port: 5600
    local_address: 127.0.0.1
    local_port: 0
    command_rate_hz: 1000.0
    max_datagrams_per_tick: 32    # most datagrams read per period (a flood cannot starve commands)
    keepalive_period_s: 0.005     # commands go out as they arrive; after this long without one, the output is resent
