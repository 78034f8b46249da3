"""The node executables' entry points (setup.py console_scripts): the stop-signal handler
first, then the node's imports, then its main (ros_support.run_node).

The imports are deferred on purpose: a node's imports (numba kernels, SciPy, rclpy) take
seconds on a loaded machine, and a Ctrl-C among them must be recorded, not raised into
code that may swallow it (rig_common.stop_signals).
"""

from __future__ import annotations

import importlib

from rig_common.stop_signals import STOP_SIGNALS


def _run(module: str) -> int:
    STOP_SIGNALS.install()
    try:
        main = importlib.import_module(module).main
    except KeyboardInterrupt:  # a second Ctrl-C during the imports
        return 0
    return 0 if STOP_SIGNALS.requested else main()


def rig_sim() -> int:
    return _run("rig_sim.node")


def damper_ctrl() -> int:
    return _run("damper_ctrl.nodes.controller_node")


def current_driver() -> int:
    return _run("damper_ctrl.nodes.driver_node")
