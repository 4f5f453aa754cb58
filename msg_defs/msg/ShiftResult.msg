# The figures of a finished shift, from a Shift goal or a scenario (topic shift_results).
# A plain message, so that `ros2 topic echo` and rosbag2 read it (the Shift action's result
# type is internal to the action). The same fields as Shift.action's result.
std_msgs/Header header         # stamp: sample time at which the shift finished
bool success                   # false: cancelled, back in the original gear
string message
uint8 final_gear               # gear engaged at the end (the original gear if cancelled)
float64 shift_time_s           # time from the start of the shift to its completion, s
float64 torque_dip_nm          # largest drop of output torque below the reference, N*m
float64 torque_overshoot_nm    # largest rise of output torque above the reference, N*m
float64 torque_rate_rms_nm_s   # RMS rate of change of output torque during the shift, N*m/s
float64 torque_rate_peak_nm_s  # peak |rate of change| of output torque, N*m/s
float64 slip_energy_j          # estimated energy dissipated in the slipping clutches, J
uint32 torque_hole_violations  # steps where commanded capacity fell short of the demand
uint32 tie_up_violations       # steps of overlap beyond the allowed bound
