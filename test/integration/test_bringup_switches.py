"""rig_bringup's per-node switches: what rig_sim's lock-step start waits for when a node is
left out for a substitute, and that leaving every node out is refused."""

from __future__ import annotations

import subprocess
import sys

from rig_loop.composition import NODES, sensors_subscribers


def test_the_start_up_wait_counts_started_readers_and_expected_substitutes():
    assert sensors_subscribers(NODES) == 2
    assert sensors_subscribers(("rig_sim", "current_driver")) == 2  # a substitute controller
    assert sensors_subscribers(("rig_sim", "damper_ctrl"), substitute_readers=0) == 1
    assert sensors_subscribers(("rig_sim",)) == 2
    assert sensors_subscribers(("rig_sim",), substitute_readers=1) == 1


def test_leaving_every_node_out_is_refused_with_one_line():
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "rig_ros.bringup",
            "--no-rig-sim",
            "--no-damper-ctrl",
            "--no-current-driver",
        ],  # fmt: skip
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    assert done.stderr.strip() == "rig_bringup: every node left out (--no-...): nothing to start"
