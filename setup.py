"""ament_python package ``clutch_tcu`` (also a plain pip-installable project).

``pip install .`` ignores setup.cfg's script dirs, so the node executables that
``ros2 run clutch_tcu <node>`` looks for in ``<prefix>/lib/clutch_tcu/`` are also
installed as small wrappers through ``data_files`` (``ros2_wrappers/``).
"""
from glob import glob

from setuptools import find_packages, setup

package_name = "clutch_tcu"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=["clutch_core*", "clutch_plant*", "clutch_thermal*", "clutch_tcu*", "clutch_sim*",
                                    "clutch_analysis*", "clutch_fleet*", "clutch_ros*", "clutch_cli*"]),
    # the C entry points compiled with OSQP's generated solver on first use (clutch_tcu/osqp_codegen.py)
    package_data={"clutch_tcu": ["osqp_codegen_shim.c"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.xml")),
        ("share/" + package_name + "/config/scenarios", glob("config/scenarios/*.yaml")),
        ("share/" + package_name + "/config/sweeps", glob("config/sweeps/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.py")),
        ("lib/" + package_name, glob("ros2_wrappers/*")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="clutch_tcu developers",
    maintainer_email="clutch-tcu@example.org",
    description="Virtual dry-clutch TCU: plant, mMPC controller, thermal FE observer, ROS 2 nodes",
    license="Apache-2.0",
    python_requires=">=3.11",
    entry_points={
        "console_scripts": [
            "clutch = clutch_cli.main:main",
            "plant_node = clutch_ros.plant_node:main",
            "tcu_node = clutch_ros.tcu_node:main",
            "thermal_node = clutch_ros.thermal_node:main",
            "composed_graph = clutch_ros.composed:main",
        ],
    },
)
