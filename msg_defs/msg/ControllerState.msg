# Internal state of the torque controller at one step, for plotting and tuning.
uint8 MODE_FEEDFORWARD_ONLY=0
uint8 MODE_PID_ONLY=1
uint8 MODE_FEEDFORWARD_PID=2

std_msgs/Header header
uint64 sample_index
uint8 mode                       # MODE_*
uint8 gear                       # active gear of the controller (1 or 2)
bool enabled                     # false: commands are zero
float64 reference_torque_nm      # total output-torque reference, N*m
float64 measured_torque_nm       # measured output torque, N*m
float64 error_nm                 # reference - measurement, N*m
float64 clutch1_feedforward_a    # inverse-model feedforward current, clutch 1, A
float64 clutch2_feedforward_a    # inverse-model feedforward current, clutch 2, A
float64 p_term_a                 # PID proportional term, A
float64 i_term_a                 # PID integral term, A
float64 d_term_a                 # PID derivative term, A
float64 clutch1_command_a        # clamped command sent to the driver, clutch 1, A
float64 clutch2_command_a        # clamped command sent to the driver, clutch 2, A
bool saturated                   # a command hit its clamp this step
string model_id                  # inverse model in use, empty when none
