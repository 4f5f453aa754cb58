# Fit of a model on one data segment (held-out unless noted).
string segment                 # segment name, e.g. "gear1_sine_1.0hz"
uint64 samples                 # samples compared
float64 fit_percent            # free-run NRMSE fit, 100*(1 - |y - yhat| / |y - mean(y)|), %
float64 rmse                   # free-run root-mean-square error, in the output's unit
float64 max_abs_error          # free-run maximum absolute error, in the output's unit
float64 vaf_percent            # free-run variance accounted for, %
float64 one_step_fit_percent   # one-step-ahead fit, %: reported, never used for acceptance
bool held_out                  # true if the segment was not used for fitting
