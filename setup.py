"""ament_python package; console scripts go to lib/fwgp_ros, where `ros2 run` looks."""

from glob import glob

from setuptools import find_packages, setup

from fwgp_ros.executables import console_scripts

PACKAGE = "fwgp_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["fwgp_ros", "fwgp_ros.*", "sim_bridge", "sim_bridge.*"]),
    package_data={"sim_bridge": ["models/*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.xml")
         + glob("config/*.rviz") + glob("config/*.foxglove.json")),
        (f"share/{PACKAGE}/config/experiments", glob("config/experiments/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
        (f"share/{PACKAGE}/models", glob("sim_bridge/models/*.xml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="fwgp_ros developers",
    maintainer_email="fwgp-ros@example.org",
    description="Learned task-space tracking control with sparse online GP forward models.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": console_scripts(),
    },
)
