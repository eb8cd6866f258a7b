# Ground reaction per foot (sum over its heel and toe contact points), indexed like name[].
std_msgs/Header header
string[] name                      # left_foot, right_foot
bool[] in_contact
geometry_msgs/Vector3[] force      # ground reaction force on the foot, world frame [N]
