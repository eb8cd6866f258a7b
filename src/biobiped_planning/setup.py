"""ament_python package biobiped_planning: executables go to lib/biobiped_planning/ so that `ros2 run biobiped_planning ...` finds them."""

from setuptools import find_packages, setup

package_name = "biobiped_planning"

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
    description="Paper Steps 1-2: excitation patterns, rigid-model forward dynamics with low-gain PD, "
                "analytic inverse of the elastic actuation; the planning node.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["planning_node = biobiped_planning.planning_node:main"]},
)
