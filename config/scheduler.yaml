# Shift scheduler. Units are in the names.
/**:
  ros__parameters:
    initial_gear: 1
    scenario_file: ''             # empty: share/mrfdct_ros/config/data/scenarios.yaml
    idle_torque_nm: 20.0          # reference held when no scenario runs
    autostart_scenario: ''        # started at the first measurement (reproducible in lockstep)
    dt_s: 0.001
    hole_tolerance_nm: 10.0       # torque-hole invariant: allowed shortfall
    max_overlap_s: 0.05           # tie-up invariant: longest overlap after the handover
    slip_speed_rad_s: 150.0
    gear1_ratio: 2.425            # eta (1 + k) of the planetary gearset
