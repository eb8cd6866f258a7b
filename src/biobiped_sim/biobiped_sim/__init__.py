"""BioBiped1 plant: configuration, geometry, actuation and motor models (pure), the MuJoCo model
and stepping API (:mod:`biobiped_sim.plant`), and the simulation node.

Importing this package imports neither MuJoCo nor rclpy; the pure modules (``config``, ``params``,
``geometry``, ``actuation``, ``motor``, ``contact``) are usable on the robot's computer too.
"""
