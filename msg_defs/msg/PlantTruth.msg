# Ground truth of the simulated bench (not available on hardware), for tests and plots.
std_msgs/Header header                 # stamp: simulated time of the step
uint64 sample_index                    # plant step counter
float64 clutch1_coil_current_a         # true coil current after driver lag and slew limit, A
float64 clutch2_coil_current_a         # A
float64 clutch1_magnetising_current_a  # coil current after the eddy-current / fluid lag, A
float64 clutch2_magnetising_current_a  # A
float64 clutch1_hysteresis_a           # Bouc-Wen hysteresis state h, A
float64 clutch2_hysteresis_a           # A
float64 clutch1_torque_nm              # torque transmitted by clutch 1, N*m
float64 clutch2_torque_nm              # torque transmitted by clutch 2, N*m
float64 output_torque_nm               # true output-shaft torque before the sensor, N*m
