# An identified discrete-time model x[k+1] = A x[k] + B u[k], y[k] = C x[k] + D u[k].
# Inputs are physical (scaling applied during fitting is already undone). The complete model,
# including structure settings a plain (A, B, C, D) cannot express, is in model_yaml.
uint8 DIRECTION_FORWARD=0   # states/outputs: torque; inputs: current and its derivatives
uint8 DIRECTION_INVERSE=1   # states/outputs: current; inputs: torque and its derivatives

std_msgs/Header header
string model_id                      # unique id, also the model file's stem
uint8 gear                           # 1 or 2; 0 for a model spanning both clutches
uint8 direction                      # DIRECTION_*
string structure                     # "dmdc", "lifted" or "local_bank"
float64 dt_s                         # sample time, s
uint32 n_states
uint32 n_inputs
uint32 n_outputs
float64[] a                          # n_states x n_states, row-major
float64[] b                          # n_states x n_inputs, row-major
float64[] c                          # n_outputs x n_states, row-major
float64[] d                          # n_outputs x n_inputs, row-major
string[] state_names
string[] state_units
string[] input_names
string[] input_units
string[] output_names
string[] output_units
float64 spectral_radius              # max |eig(A)|; < 1 for an accepted model
ModelFit[] fits                      # per-segment fit metrics
string[] source_bags                 # bag paths the model was identified from
string[] source_topics               # topic:field paths used as inputs and outputs
builtin_interfaces/Time window_start # first sample used
builtin_interfaces/Time window_end   # last sample used
string model_yaml                    # the model file's full text (canonical form)
