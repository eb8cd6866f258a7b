# A planned motor trajectory (paper Steps 1-2), sampled at the times in time_from_start.
# Arrays are row-major [sample][motor]: value of motor j at sample k is at k * len(motor_names) + j.
std_msgs/Header header
string kind                        # "model_based" or "excitation"
string[] motor_names
string[] joint_names
builtin_interfaces/Duration[] time_from_start
float64[] position                 # theta_d [rad]
float64[] velocity                 # theta_dot_d [rad/s]
float64[] acceleration             # theta_ddot_d [rad/s^2]
float64[] torque                   # tau_m,d, motor torque on the output side [N m]
float64[] feedforward_voltage      # u_ff [V]
float64[] feedforward_current      # i_d [A]
float64[] joint_position           # q_hat the plan came from [rad], [sample][joint]
float64[] joint_torque             # tau_hat_e,J the plan came from [N m], [sample][joint]
string[] violations                # spans where the plan was clamped (u-SEA push, supply voltage)
