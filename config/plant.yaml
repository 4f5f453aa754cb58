# Simulated MRFDCT bench (plant node and mrfdct_ros.plant.BenchPlant). Units are in the names.
# The physics comes from a named profile (mrfdct_ros/plant/profiles.py); how paper_bench was
# calibrated against the paper, and what each value gives, is in docs/plant_calibration.md.
# Pick the other profile with `-p profile:=hysteretic` (read-only: set at start), or set any
# single physics value over the profile, e.g. `-p physics.torque_noise_nm:=0.5` or a
# physics: {...} section here. `ros2 param dump /bench/plant` shows every value in force.
/**:
  ros__parameters:
    profile: paper_bench            # paper_bench (calibrated) or hysteretic (stress case)
    clock_mode: lockstep            # lockstep (publishes /clock, waits for each command) or realtime
    lockstep_timeout_s: 5.0         # wall time to wait for a step's command before holding the last
                                    # (a backstop: the driver answers for a silent controller sooner;
                                    # on a loaded machine a held command would change the results)
    max_catch_up_steps: 50          # realtime: most samples published per timer tick (the rest skipped)
    seed: 0                         # every random draw (sensor noise) comes from this seed
