"""Flood /rig/damper_force with stale and foreign forces as fast as one Python publisher can,
for a given time; print how many were sent and at what rate (issue 15 item 6).

    python -m test.ros_peers.flood RUN_ID SECONDS SUBSCRIBERS [dry]

It starts once SUBSCRIBERS subscriptions of /rig/damper_force have matched (rig_sim and
the test's watcher: 2).

With ``dry`` it runs the same loop without publishing: the control run, which costs the
machine the same CPU. Odd messages name no run (run_id 0, as a default-constructed message
or a foreign tool); even ones name the loop's run but answer step 0 (stale).
"""

from __future__ import annotations

import sys
import time

import rclpy
from roller_rig_msgs.msg import DamperForce

from rig_studies.ros_support import LOOP_QOS


def main() -> int:
    run_id, seconds, subscribers = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
    dry = sys.argv[4:] == ["dry"]
    rclpy.init()
    node = rclpy.create_node("force_flooder")
    publisher = node.create_publisher(DamperForce, "/rig/damper_force", LOOP_QOS)
    while publisher.get_subscription_count() < subscribers:
        rclpy.spin_once(node, timeout_sec=0.05)  # the test's timeout bounds this wait
    foreign = DamperForce(run_id=0, answers_step_index=0, force=[1e4] * 4)
    stale = DamperForce(run_id=run_id, answers_step_index=0, force=[1e4] * 4)
    sent, start = 0, time.monotonic()
    end = start + seconds
    publish = (lambda message: None) if dry else publisher.publish
    while time.monotonic() < end:
        publish(foreign if sent % 2 else stale)
        sent += 1
    rate = sent / (time.monotonic() - start)
    print(
        f"flood{' (dry)' if dry else ''}: sent {sent} forces in {seconds:.1f} s = {rate:.0f} Hz",
        flush=True,
    )
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
