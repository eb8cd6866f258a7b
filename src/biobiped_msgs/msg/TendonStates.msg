# Elastic structures (SEAs and passive tendon springs), indexed like name[].
std_msgs/Header header
string[] name          # left_vas, left_pl, left_sol, left_ta, left_gl_ilio, left_rf, left_bf, left_gas, right_...
float64[] elongation   # spring elongation (negative: slack by that much) [m]; b-SEA: theta - q [rad]
float64[] force        # spring force [N] (tension >= 0 for tendons); b-SEA: torque [N m]
bool[] slack           # true when a tension-only structure transmits nothing
