# State of the motor drives, one entry per motor, indexed like name[] (as sensor_msgs/JointState).
# Motor angle is on the gearbox output side (same scale as the joint it drives); rotor = n_g * angle.
std_msgs/Header header
string[] name          # left_hip_motor, left_knee_motor, ...
float64[] position     # theta, output side [rad]
float64[] velocity     # theta_dot, output side [rad/s]
float64[] current      # armature current i [A]
float64[] voltage      # terminal voltage u actually applied (after saturation) [V]
float64[] torque       # motor torque n_g * k_t * i on the output side [N m]
float64[] energy       # electrical energy drawn, integral of u i dt since the last reset [J]
