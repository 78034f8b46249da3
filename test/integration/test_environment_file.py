"""The environment file scripts/setup.sh writes (.venv/roller_rig_env.sh): what a ROS 2
install's setup.bash would set, so ROS tools (ros2 doctor, rosdep, launch) see Jazzy, and the
DDS defaults of README "Lab network": loopback only, a domain of the user's own (issue 15)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ENV_FILE = Path(sys.prefix) / "roller_rig_env.sh"  # the venv the tests run in
PROFILE = Path(__file__).resolve().parents[2] / "config" / "dds" / "fastdds_localhost.xml"
needs_env_file = pytest.mark.skipif(
    not ENV_FILE.is_file(), reason="no environment file: run ./rig setup"
)


def sourced(names: tuple[str, ...], **preset: str) -> tuple[dict[str, str], str]:
    """``names`` after sourcing the environment file in a clean shell that has only
    ``preset`` set, and what sourcing printed on stderr."""
    script = f'source "{ENV_FILE}" && printf "%s|" ' + " ".join(f'"${n}"' for n in names)
    result = subprocess.run(
        ["env", "-i", f"HOME={Path.home()}", "PATH=/usr/bin:/bin"]
        + [f"{k}={v}" for k, v in preset.items()]
        + ["bash", "-c", script],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    return dict(zip(names, result.stdout.split("|"), strict=False)), result.stderr


@needs_env_file
def test_environment_file_exports_the_ros_distro_from_a_clean_shell():
    names = ("ROS_DISTRO", "ROS_VERSION", "ROS_PYTHON_VERSION", "ROS_AUTOMATIC_DISCOVERY_RANGE")
    values, _ = sourced(names)
    assert values == dict(zip(names, ["jazzy", "2", "3", "LOCALHOST"], strict=True))


@needs_env_file
def test_default_domain_is_the_users_own_outside_the_test_range_and_printed():
    values, printed = sourced(("ROS_DOMAIN_ID",))
    domain_id = int(values["ROS_DOMAIN_ID"])
    assert domain_id == 215 + os.getuid() % 18  # 215-232: above the tests' 1-100
    assert f"[roller_rig] ROS_DOMAIN_ID={domain_id}, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in (
        printed
    )
    assert sourced(("ROS_DOMAIN_ID",), ROS_DOMAIN_ID="7")[0] == {"ROS_DOMAIN_ID": "7"}


@needs_env_file
def test_loopback_profile_only_under_localhost_and_never_over_the_users():
    names = ("FASTRTPS_DEFAULT_PROFILES_FILE",)
    profile = Path(sourced(names)[0]["FASTRTPS_DEFAULT_PROFILES_FILE"])
    assert profile.read_bytes() == PROFILE.read_bytes()  # the installed copy
    assert sourced(names, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET")[0] == {names[0]: ""}
    assert sourced(names, FASTRTPS_DEFAULT_PROFILES_FILE="/mine.xml")[0] == {names[0]: "/mine.xml"}
    assert sourced(names, FASTDDS_DEFAULT_PROFILES_FILE="/mine.xml")[0] == {names[0]: ""}
