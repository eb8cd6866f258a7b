"""ament_python package biobiped_bringup: executables go to lib/biobiped_bringup/ so that `ros2 run biobiped_bringup ...` finds them."""

from setuptools import find_packages, setup

package_name = "biobiped_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="BioBiped developers",
    maintainer_email="biobiped@example.com",
    description="Running the BioBiped stack: process runner, bag recorder and player, experiments, reports, the biobiped CLI.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["biobiped = biobiped_bringup.cli:run", "recorder = biobiped_bringup.cli:recorder_main",
                                      "ros2 = biobiped_bringup.ros2:console"]},
)
