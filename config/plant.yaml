# Simulated MRFDCT bench (plant node and mrfdct_ros.plant.BenchPlant). Units are in the names.
# Values marked (A) in ../shared/DESIGN.md section 3 are assumptions, not measurements.
/**:
  ros__parameters:
    clock_mode: lockstep            # lockstep (publishes /clock, waits for each command) or realtime
    lockstep_timeout_s: 5.0         # wall time to wait for a step's command before holding the last
                                    # (a backstop: the driver answers for a silent controller sooner;
                                    # on a loaded machine a held command would change the results)
    max_catch_up_steps: 50          # realtime: most samples published per timer tick (the rest skipped)
    seed: 0                         # every random draw (sensor noise) comes from this seed
    physics:
      sample_time_s: 0.001
      i_max_a: 2.0                  # coil command clip
      coil_resistance_ohm: 4.0
      coil_inductance_h: 0.12
      driver_time_constant_s: 0.005 # current loop of the coil driver
      supply_voltage_v: 24.0
      freewheel_voltage_v: 0.7      # unipolar driver: current decays through the freewheel diode
      magnetising_time_constant_s: 0.004   # eddy-current / fluid lag
      field_saturation_a_m: 250000.0
      field_current_scale_a: 2.0
      bouc_wen_a: 0.7
      bouc_wen_beta_per_a: 10.0
      bouc_wen_gamma_per_a: 7.5
      rate_dependence: 0.5          # a_r: loop grows with |dx/dt|
      rate_reference_a_s: 5.0
      volume_fraction: 0.32         # MR fluid particle fraction (Carlson yield-stress fit)
      clutch1_capacity_nm: 40.0
      clutch2_capacity_nm: 100.0
      viscous_nm_s: 0.02
      drag_nm: 0.5
      planetary_ratio: 1.5
      planetary_efficiency: 0.97
      slip_speed_rad_s: 150.0       # both clutches slip at motor speed on the locked bench
      slip_smoothing_rad_s: 1.0
      sensor_natural_frequency_rad_s: 376.99111843077515   # 2*pi*60 Hz shaft mode
      sensor_damping: 0.2
      torque_noise_nm: 0.3
      torque_range_nm: 200.0
      torque_bits: 12
      current_noise_a: 0.02
      current_lsb_a: 0.0066
