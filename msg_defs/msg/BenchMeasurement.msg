# One sample of the bench sensors: raw from the plant or the bench controller, calibrated
# when published by the driver.
uint32 STATUS_OK=0
uint32 STATUS_WATCHDOG=1          # no fresh command: currents ramped to zero
uint32 STATUS_EMERGENCY_STOP=2    # latched e-stop active
uint32 STATUS_TIE_UP=4            # both clutches energised outside an announced shift
uint32 STATUS_SENSOR_FAULT=8      # NaN, out-of-range or stale feedback
uint32 STATUS_CURRENT_LIMITED=16  # a command was clipped by the current or slew limit

std_msgs/Header header            # stamp: time the sample was taken
uint64 sample_index               # plant step counter of this sample
float64 clutch1_current_a         # measured clutch 1 coil current, A
float64 clutch2_current_a         # measured clutch 2 coil current, A
float64 output_torque_nm          # output-shaft torque from the torque sensor, N*m
float64 input_speed_rad_s         # clutch input (motor side) speed, rad/s
float64 output_speed_rad_s        # output-shaft speed, rad/s (0 on the locked bench)
uint32 status                     # bit field of STATUS_* flags
