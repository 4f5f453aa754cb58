# Gear state owned by the shift scheduler (published transient-local).
uint8 GEAR_NONE=0
uint8 GEAR_1=1
uint8 GEAR_2=2

uint8 STATE_GEAR_1=1
uint8 STATE_GEAR_2=2
uint8 STATE_UPSHIFTING=3
uint8 STATE_DOWNSHIFTING=4
uint8 STATE_FAULT=5

std_msgs/Header header
uint8 state                # one of STATE_*
uint8 gear                 # engaged gear; during a shift, the off-going gear (GEAR_*)
uint8 target_gear          # gear being shifted to; equals gear when not shifting
bool shift_active          # true while both clutches may legitimately carry torque
float64 shift_time_left_s  # while shift_active: the longest the overlap may still last, s
                           # (remaining handover + max overlap); the driver ends the
                           # announcement after it (0: the driver's max_shift_announcement_s)
float64 shift_progress     # 0..1 through the torque handover
string scenario            # name of the running scenario, empty when none
