"""ament_python package biobiped_model: the robot model, pure (numpy, scipy, numba; no rclpy, no MuJoCo)."""

from setuptools import find_packages, setup

package_name = "biobiped_model"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", ["config/biobiped1.yaml", "config/robots.yaml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="BioBiped developers",
    maintainer_email="biobiped@example.com",
    description="BioBiped1 robot model: typed config, geometry, actuation laws (paper eqs. 1-11), motor model, "
                "contact law, motor trajectories. No ROS, no MuJoCo.",
    license="Apache-2.0",
)
