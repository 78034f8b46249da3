"""MCAP channels carry rosbag2's metadata: ``offered_qos_profiles`` (a YAML list of the
publishers' QoS, rosbag2 metadata version 9) and ``topic_type_hash`` (issue 16)."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
import yaml

rclpy = pytest.importorskip("rclpy", reason="needs the sourced workspace (./rig test)")
from mcap.reader import make_reader  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.qos import (  # noqa: E402
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from roller_rig_msgs.msg import DamperForce  # noqa: E402

from rig_ros.mcap_io import RosMcapWriter  # noqa: E402

INFINITE = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE as rmw_time_t


def _channel_metadata(path) -> dict[str, dict[str, str]]:
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    return {channel.topic: dict(channel.metadata) for channel in summary.channels.values()}


def test_writer_puts_the_offered_profiles_in_rosbag2s_form(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability, QosHistory, QosReliability

    latched = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        deadline=Duration(seconds=1, nanoseconds=500_000_000),
        liveliness=LivelinessPolicy.AUTOMATIC,
    )
    bag = tmp_path / "qos.mcap"
    writer = RosMcapWriter(bag)
    writer.offer("/rig/layout", [latched], "RIHS01_" + "ab" * 32)
    writer.write("/rig/layout", DamperForce(force=[1.0]), log_time_ns=1)
    writer.write("/rig/other", DamperForce(force=[2.0]), log_time_ns=2)  # never offered
    with pytest.raises(ValueError, match="before its first message"):
        writer.offer("/rig/layout", [latched])
    writer.close()

    metadata = _channel_metadata(bag)
    assert yaml.safe_load(metadata["/rig/layout"]["offered_qos_profiles"]) == [
        {
            "history": "keep_last",
            "depth": 1,
            "reliability": "reliable",
            "durability": "transient_local",
            "deadline": {"sec": 1, "nsec": 500_000_000},
            "lifespan": {"sec": 0, "nsec": 0},
            "liveliness": "automatic",
            "liveliness_lease_duration": {"sec": 0, "nsec": 0},
            "avoid_ros_namespace_conventions": False,
        }
    ]
    assert metadata["/rig/layout"]["topic_type_hash"] == "RIHS01_" + "ab" * 32
    assert yaml.safe_load(metadata["/rig/other"]["offered_qos_profiles"]) == []
    # rosbags (the reader the README names) reads them back as rosbag2's
    with AnyReader([bag]) as reader:
        offered = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    (profile,) = offered["/rig/layout"]
    assert profile.history == QosHistory.KEEP_LAST and profile.depth == 1
    assert profile.reliability == QosReliability.RELIABLE
    assert profile.durability == QosDurability.TRANSIENT_LOCAL
    assert (profile.deadline.sec, profile.deadline.nsec) == (1, 500_000_000)
    assert offered["/rig/other"] == []


def test_rigctl_record_stores_what_the_publisher_offers(tmp_path, ros_env):
    """rigctl record takes the QoS from the graph, as rosbag2's recorder does: here a
    transient-local, depth-1 publisher (which no default would guess)."""
    topic = "/qos_probe/damper_force"
    latched = QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    rclpy.init()
    node = rclpy.create_node("qos_probe")
    publisher = node.create_publisher(DamperForce, topic, latched)
    bag = tmp_path / "probe.mcap"
    record = subprocess.Popen(
        [sys.executable, "-m", "rig_cli.main", "record", str(bag), topic, "--duration", "1"],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while record.poll() is None and time.monotonic() < deadline:
            publisher.publish(DamperForce(force=[1.0, 2.0]))
            rclpy.spin_once(node, timeout_sec=0.05)
        assert record.poll() is not None, "rigctl record did not finish"
        out, err = record.communicate()
        assert record.returncode == 0, err
        (info,) = node.get_publishers_info_by_topic(topic)
        type_hash = str(info.topic_type_hash)
    finally:
        if record.poll() is None:
            record.kill()
            record.wait()
        node.destroy_node()
        rclpy.try_shutdown()
    assert f"{topic}: " in out and f"{topic}: 0 messages" not in out, out
    metadata = _channel_metadata(bag)[topic]
    (offered,) = yaml.safe_load(metadata["offered_qos_profiles"])
    # DDS discovery does not carry a remote writer's history and depth: rmw reports them
    # as unknown and 0 (ros2 bag record's bags show the same); an rmw that does: keep_last 1
    assert (offered["history"], offered["depth"]) in (("unknown", 0), ("keep_last", 1))
    assert (offered["reliability"], offered["durability"]) == ("reliable", "transient_local")
    # what the DDS reports for "not set": infinite, as in bags ros2 bag record writes
    assert offered["deadline"] == offered["lifespan"] == INFINITE
    assert offered["liveliness"] == "automatic"
    assert metadata["topic_type_hash"] == type_hash and type_hash.startswith("RIHS01_")
