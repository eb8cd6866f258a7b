"""The ROS helpers every node of the stack uses: configs as declared parameters and the spin and
signal helpers (``ros_params``), the topics' QoS profiles (``qos``), stamps and message codecs with
the CDR fast path (``messages``), MotorTrajectory messages (``trajectory_msgs``), finding an
executable as ``ros2 run`` does (``executables``). No MuJoCo.
"""
