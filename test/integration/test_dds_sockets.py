"""Loopback-only DDS under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (issue 15).

rmw_fastrtps's own LOCALHOST setup binds 0.0.0.0 and the LAN addresses; the node
executables run with the shipped profile instead (ros_support.default_to_localhost,
config/dds/fastdds_localhost.xml). One real rig_sim process: every socket it holds is on
127.0.0.1, it exchanges data with a peer started the ordinary way (this test process:
plain LOCALHOST, no profile) and maps no Fast DDS shared memory (a process killed while
creating its shared-memory port left a segment that hung the next participant's start:
the profile's comment), and the rules that decide when the profile applies are checked
one by one.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from rig_ros_common import ros_support

LOOPBACK = ("127.0.0.1", "::1")
SHM_SEGMENT = re.compile(r"/dev/shm/(?:sem\.)?fastrtps_(port\d+\w*|[0-9a-f]{16})$")


def socket_addresses(pid: int) -> list[str]:
    """Local address:port of every UDP and TCP socket of ``pid`` (``ss -tuapnH``)."""
    out = subprocess.run(["ss", "-tuapnH"], capture_output=True, text=True, check=True).stdout
    return [line.split()[4] for line in out.splitlines() if f"pid={pid}," in line]


def shm_segments(pid: int) -> set[str]:
    """The Fast DDS shared-memory segments ``pid`` has mapped: data segments and ports,
    its own and its peers'."""
    maps = Path(f"/proc/{pid}/maps").read_text().splitlines()
    return {m.group(1) for line in maps if (m := SHM_SEGMENT.search(line))}


def host(address: str) -> str:
    return address.rsplit(":", 1)[0].strip("[]")


@pytest.mark.skipif(shutil.which("ss") is None, reason="needs ss (iproute2)")
def test_rig_sim_binds_loopback_only_and_maps_no_shared_memory(ros_env):
    rclpy = pytest.importorskip("rclpy", reason="needs the sourced workspace (./rig test)")
    from diagnostic_msgs.msg import DiagnosticArray

    from test.ros_peers.loop import LIB, STARTUP_CEILING_S, stop_processes

    env = {k: v for k, v in ros_env.items() if k not in ros_support.PROFILE_VARIABLES}
    # as without the environment file: the executable applies the profile itself
    rig = subprocess.Popen([str(LIB / "rig_sim"), "--ros-args", "-r", "__ns:=/rig"], env=env)
    rclpy.init()
    node = rclpy.create_node("socket_watch")
    diagnostics: list[DiagnosticArray] = []
    node.create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append, 10)
    try:
        # ready: rig_sim in the graph and its diagnostics reached us (data both ways:
        # samples to us, acknowledgements back, as the /diagnostics QoS is reliable)
        deadline = time.monotonic() + STARTUP_CEILING_S
        while not diagnostics:
            assert rig.poll() is None, f"rig_sim exited with {rig.returncode}"
            assert time.monotonic() < deadline, "no diagnostics from rig_sim"
            rclpy.spin_once(node, timeout_sec=0.2)
        addresses = socket_addresses(rig.pid)
        segments = shm_segments(rig.pid)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        codes = stop_processes([rig])
    assert addresses, "rig_sim holds no socket at all: ss saw none"
    outside = [a for a in addresses if host(a) not in LOOPBACK]
    assert not outside, f"rig_sim sockets off loopback: {outside} (all: {addresses})"
    assert not segments, f"rig_sim mapped Fast DDS shared memory: {segments}"
    assert codes == [0]


# ---------------------------------------------------------------- when the profile applies

OURS = str(ros_support.localhost_profile())


@pytest.fixture
def env(monkeypatch):
    """A clean DDS environment for default_to_localhost (restored after the test)."""
    for name in (
        "ROS_AUTOMATIC_DISCOVERY_RANGE",
        "RMW_IMPLEMENTATION",
        *ros_support.PROFILE_VARIABLES,
    ):
        monkeypatch.setenv(name, "")  # recorded even if unset, so what the test sets goes
        monkeypatch.delenv(name)
    return monkeypatch


def _dds() -> tuple[str | None, str | None]:
    import os

    return os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE"), os.environ.get(
        "FASTRTPS_DEFAULT_PROFILES_FILE"
    )


@pytest.mark.parametrize("discovery", [None, "LOCALHOST"])
def test_localhost_or_unset_runs_rmw_on_the_loopback_profile(env, discovery):
    if discovery:
        env.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", discovery)
    assert "loopback-only" in ros_support.default_to_localhost()
    assert _dds() == ("SYSTEM_DEFAULT", OURS)
    assert "loopback-only" in ros_support.default_to_localhost()  # a child: unchanged
    assert _dds() == ("SYSTEM_DEFAULT", OURS)


def test_the_environment_files_copy_counts_as_ours(env, tmp_path):
    copy = tmp_path / "fastdds_localhost.xml"  # e.g. install/'s copy vs the source tree's
    copy.write_bytes(Path(OURS).read_bytes())
    env.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(copy))
    ros_support.default_to_localhost()
    assert _dds() == ("SYSTEM_DEFAULT", OURS)


@pytest.mark.parametrize("variable", ros_support.PROFILE_VARIABLES)
def test_a_users_own_profile_is_left_alone(env, tmp_path, variable):
    own = tmp_path / "mine.xml"
    own.write_text("<dds/>")
    env.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setenv(variable, str(own))
    assert "left to the user" in ros_support.default_to_localhost()
    assert _dds()[0] == "LOCALHOST"
    import os

    assert os.environ[variable] == str(own)


def test_another_rmw_is_left_alone(env):
    env.setenv("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp")
    ros_support.default_to_localhost()
    assert _dds() == ("LOCALHOST", None)


def test_subnet_lab_mode_drops_the_inherited_loopback_profile(env):
    env.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    env.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", OURS)  # the environment file's, say
    assert "Fast DDS defaults" in ros_support.default_to_localhost()
    assert _dds() == ("SUBNET", None)
