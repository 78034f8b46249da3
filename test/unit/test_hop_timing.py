"""The bench's hop probe (rig_ros_common.hop_timing): the stages of a hop from its stamps."""

from __future__ import annotations

import pytest

from rig_ros_common import hop_timing


def test_stages_are_the_differences_of_the_stamps_and_survive_the_file(tmp_path):
    probe = hop_timing.HopProbe(tmp_path, "damper_ctrl")
    for k in range(101):  # delivery k us, wait 2k us, callback 50 us, on one clock [ns]
        source = 1_000_000_000 * k
        info = {"source_timestamp": source, "received_timestamp": source + 1_000 * k}
        probe.record("/rig/sensors", info, source + 3_000 * k, source + 3_000 * k + 50_000)
    probe.write()
    summary = hop_timing.read_probes(tmp_path)["damper_ctrl"]["/rig/sensors"]
    assert summary["count"] == 101
    assert summary["delivery"] == {"min_us": 0.0, "p50_us": 50.0, "p99_us": 99.0, "max_us": 100.0}
    assert summary["wait"]["p50_us"] == pytest.approx(100.0)
    assert summary["callback"] == {"min_us": 50.0, "p50_us": 50.0, "p99_us": 50.0, "max_us": 50.0}


def test_the_probe_is_off_unless_asked_for(monkeypatch, tmp_path):
    monkeypatch.delenv(hop_timing.ENV, raising=False)
    assert hop_timing.hop_probe("rig_sim") is None
    monkeypatch.setenv(hop_timing.ENV, str(tmp_path))
    assert hop_timing.hop_probe("rig_sim").path.parent == tmp_path
