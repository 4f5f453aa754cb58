# Coil currents of both clutches: a command (to the driver or the plant) or a measurement.
std_msgs/Header header      # stamp: time the command was issued / the sample was taken
uint64 sample_index         # control step the command is for (lockstep mode pairs it with the plant step)
float64 clutch1_current_a   # clutch 1 (internal clutch -> sun gear, gear 1) coil current, A
float64 clutch2_current_a   # clutch 2 (external clutch -> carrier, gear 2) coil current, A
