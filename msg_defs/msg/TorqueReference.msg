# Output-torque reference with analytic derivatives, in total and split per clutch
# (the split matters during a clutch-to-clutch shift).
std_msgs/Header header
uint64 sample_index                  # step the reference is for
uint8 gear                           # gear the total reference is meant for (1 or 2)
bool derivatives_valid               # false: the *_rate / *_accel fields are not analytic
float64 torque_nm                    # total output-torque reference, N*m
float64 torque_rate_nm_s             # first time derivative, N*m/s
float64 torque_accel_nm_s2           # second time derivative, N*m/s^2
float64 clutch1_torque_nm            # output torque to be carried through clutch 1, N*m
float64 clutch1_torque_rate_nm_s     # N*m/s
float64 clutch1_torque_accel_nm_s2   # N*m/s^2
float64 clutch2_torque_nm            # output torque to be carried through clutch 2, N*m
float64 clutch2_torque_rate_nm_s     # N*m/s
float64 clutch2_torque_accel_nm_s2   # N*m/s^2
