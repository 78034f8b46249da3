"""examples/hil_controller.py with one deliberate contract violation, for rigctl hil-check's
tests: ``wrong_index`` (answers name step k-1), ``nan`` (a NaN current from step 5 on) or
``silent`` (subscribes, never answers).

    python -m test.ros_peers.faulty_controller FAULT [--ros-args ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from roller_rig_msgs.msg import DamperCurrent

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))
from hil_controller import SkyhookController  # noqa: E402

FAULTS = ("wrong_index", "nan", "silent")


def faulty(fault: str, publish):
    """``publish`` with the fault applied to a copy of each outgoing command."""

    def send(msg: DamperCurrent) -> None:
        out = DamperCurrent(
            header=msg.header,
            run_id=msg.run_id,
            answers_step_index=msg.answers_step_index,
            mode=msg.mode,
            damper_names=list(msg.damper_names),
            current=list(msg.current),
        )
        if fault == "silent":
            return
        if fault == "wrong_index" and out.answers_step_index > 0:
            out.answers_step_index -= 1
        if fault == "nan" and out.answers_step_index >= 5:
            out.current = [float("nan")] + list(out.current[1:])
        publish(out)

    return send


def main() -> int:
    fault = sys.argv[1]
    if fault not in FAULTS:
        print(f"faulty_controller: fault {fault!r}: one of {', '.join(FAULTS)}", file=sys.stderr)
        return 2
    rclpy.init(args=sys.argv)
    node = SkyhookController()
    node.pub.publish = faulty(fault, node.pub.publish)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
