# One command per motor, indexed like name[]. The drive executes it at its own (physics) rate:
#   VOLTAGE:   u = voltage
#   IMPEDANCE: u = feedforward_voltage + kp (position - theta) + kd (velocity - theta_dot)
# and saturates u at the supply voltage. Fields a mode does not use are ignored but must be present
# (every array has the length of name[]).
uint8 VOLTAGE=0
uint8 IMPEDANCE=1

std_msgs/Header header      # stamp: the sim time of the state this command was computed from
string[] name               # left_hip_motor, ...
uint8[] mode                # VOLTAGE or IMPEDANCE
float64[] voltage           # [V] (VOLTAGE)
float64[] position          # theta_d, output side [rad] (IMPEDANCE)
float64[] velocity          # theta_dot_d [rad/s] (IMPEDANCE)
float64[] kp                # [V/rad] (IMPEDANCE)
float64[] kd                # [V s/rad] (IMPEDANCE)
float64[] feedforward_voltage  # u_ff [V] (IMPEDANCE)
