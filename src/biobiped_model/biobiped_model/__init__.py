"""BioBiped1's robot model, shared by the simulator, the planner and the controller: the typed
configuration (``config``, ``params``), the leg geometry (``geometry``), the actuation laws of the
paper's eqs. 1-11 forward and inverse (``actuation``), the cable, contact and drive laws
(``laws``, ``contact``), the motor model (``motor``) and motor trajectories (``trajectory``).

Importable with numpy, scipy, PyYAML and numba only: no rclpy, no MuJoCo
(tests/test_architecture.py checks it), so the controller runs on the robot without the simulator.
"""
