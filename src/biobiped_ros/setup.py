"""ament_python package biobiped_ros: the ROS helpers every node uses (configs as parameters, spinning and
signals, QoS profiles, stamps, message codecs with the CDR fast path)."""

from setuptools import find_packages, setup

package_name = "biobiped_ros"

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
    description="ROS helpers of the BioBiped stack: configs as ROS parameters, spin and signal helpers, QoS, "
                "stamps, message codecs (CDR fast path). No MuJoCo.",
    license="Apache-2.0",
)
