"""The simulated BioBiped1: the MuJoCo model built from :mod:`biobiped_model` (``mjcf``, ``model``,
``statics``), the compiled physics step (``kernel``), the stepping API (``plant``), and the
simulation node (``sim_node`` with its ROS-free core ``sim_core``; ``model_info``).
"""
