"""ament_python package biobiped_control: executables go to lib/biobiped_control/ so that `ros2 run biobiped_control ...` finds them."""

from setuptools import find_packages, setup

package_name = "biobiped_control"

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
    description="Feedforward + PD motor control at a fixed rate on hardware-shaped topics; the controller node.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["controller_node = biobiped_control.controller_node:main"]},
)
