"""ament_python package ``roller_rig``: nodes, physics and control cores, study tools."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "roller_rig"


def share(subfolder: str, pattern: str) -> tuple[str, list[str]]:
    """Install files matching ``pattern`` under share/roller_rig/<subfolder>."""
    return (f"share/{PACKAGE}/{subfolder}", sorted(glob(pattern)))


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(
        include=[
            "rig_common",
            "rig_common.*",
            "rig_sim",
            "rig_sim.*",
            "damper_ctrl",
            "damper_ctrl.*",
            "rig_loop",
            "rig_loop.*",
            "rig_ros_common",
            "rig_ros_common.*",
            "rig_ros",
            "rig_ros.*",
            "rig_studies",
            "rig_studies.*",
            "rig_cli",
            "rig_cli.*",
        ]
    ),
    package_data={
        "rig_sim.core": ["batch_kernels.c"]
    },  # compiled on first use (rig_sim/core/native.py)
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        share("launch", "launch/*.launch.py"),
        share("config", "config/*.yaml"),
        share("config/vehicles", "config/vehicles/*.yaml"),
        share("config/dampers", "config/dampers/*.yaml"),
        share("config/scenarios", "config/scenarios/*.yaml"),
        share("config/excitation", "config/excitation/*"),
        share("config/dds", "config/dds/*.xml"),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="roller_rig maintainers",
    maintainer_email="maintainers@roller-rig.org",
    description="Roller-rig emulator with semi-active MR dampers (ROS 2 Jazzy)",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "rig_sim = rig_cli.nodes:rig_sim",
            "damper_ctrl = rig_cli.nodes:damper_ctrl",
            "current_driver = rig_cli.nodes:current_driver",
            "rig_bringup = rig_ros.bringup:main",
            "rigctl = rig_cli.main:main",
        ],
    },
)
