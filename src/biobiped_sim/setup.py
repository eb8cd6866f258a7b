"""ament_python package biobiped_sim: executables go to lib/biobiped_sim/ so that `ros2 run biobiped_sim ...` finds them."""

from setuptools import find_packages, setup

package_name = "biobiped_sim"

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
    description="BioBiped1 plant: the MuJoCo model with SEAs, tendon springs, DC motors and compliant contact "
                "(built from biobiped_model), the compiled physics step; the simulation node.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["model_info = biobiped_sim.model_info:main", "sim_node = biobiped_sim.sim_node:main"]},
)
