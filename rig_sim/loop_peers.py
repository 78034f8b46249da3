"""rig_sim's view of its peers: who may answer (the paired driver) and which recorders
hold the lock-step loop (docs/hil.md, "Attribution" and docs/recording.md).

rclpy in Jazzy does not tell a subscription which publisher sent a message, so a force is
attributed by its run id (only a peer reading this run's sensors knows it) and the
publishers on the loop topics are counted from the ROS graph: a second one is named with
its GID, and in lockstep refuses the run before its first step.
"""

from __future__ import annotations

from collections.abc import Iterable


def endpoint_name(info) -> str:
    """Fully qualified node name of a TopicEndpointInfo."""
    namespace = info.node_namespace.rstrip("/")
    return f"{namespace}/{info.node_name}"


def name_known(info) -> bool:
    """The graph can list an endpoint before its node's name has been discovered."""
    return "_NODE_NAME_UNKNOWN_" not in info.node_name


def endpoint_gid(info) -> str:
    """A TopicEndpointInfo's GID as ros2 topic info prints it (dotted hex)."""
    return ".".join(f"{byte:02x}" for byte in info.endpoint_gid)


class PublisherCensus:
    """The publishers of /rig/damper_force and /rig/sensors, and who should not be one."""

    def __init__(self, paired_driver: str, own_name: str, force_topic: str) -> None:
        self.configured = paired_driver
        self.paired = paired_driver  # '' until the sole publisher is seen
        self.own_name = own_name
        self.force_topic = force_topic
        self.foreign_forces: list[str] = []
        self.foreign_rigs: list[str] = []
        self.unnamed = 0  # publishers whose node name the graph does not know yet

    def paired_present(self, force_publishers: Iterable) -> bool:
        """Every force publisher's node name is known, and a named paired driver is among
        them (a lockstep start waits for both)."""
        force_publishers = list(force_publishers)
        if not all(name_known(info) for info in force_publishers):
            return False
        names = {endpoint_name(info) for info in force_publishers}
        return not self.configured or self.configured in names

    def update(
        self, force_publishers: Iterable, sensors_publishers: Iterable = (), *, pair: bool = True
    ) -> None:
        """Take the graph's publishers; with ``pair`` (the run has started), a sole force
        publisher becomes the paired driver if none is yet."""
        force_publishers = list(force_publishers)
        self.unnamed = sum(not name_known(info) for info in force_publishers)
        forces = [
            (endpoint_name(info), endpoint_gid(info))
            for info in force_publishers
            if name_known(info)
        ]
        if pair and not self.paired and len(forces) == 1 and not self.unnamed:
            self.paired = forces[0][0]
        self.foreign_forces = [
            f"{name} (GID {gid})" for name, gid in forces if self.paired and name != self.paired
        ]
        if not self.paired and len(forces) > 1:
            self.foreign_forces = [f"{name} (GID {gid})" for name, gid in forces]
        self.foreign_rigs = [
            f"{endpoint_name(info)} (GID {endpoint_gid(info)})"
            for info in sensors_publishers
            if name_known(info) and endpoint_name(info) != self.own_name
        ]

    def refusal(self) -> str:
        """(lockstep start) why the run must not start, or '': more than one force publisher
        and none named by paired_driver (a named one makes the others ERRORs only)."""
        if self.foreign_forces and not self.configured:
            return (
                f"refusing to start: {self.force_topic} has publishers other than the paired "
                f"driver {self.paired or '(none paired: more than one at start)'}: "
                f"{', '.join(self.foreign_forces)} (set paired_driver to choose one)"
            )
        return ""

    def intruders(self) -> str:
        """'' or the ERROR text naming every publisher that should not be there."""
        parts = []
        if self.foreign_forces:
            parts.append(
                f"foreign publisher on {self.force_topic} (paired: {self.paired or 'none'}): "
                + ", ".join(self.foreign_forces)
            )
        if self.foreign_rigs:
            parts.append("another rig publishes the sensors: " + ", ".join(self.foreign_rigs))
        return "; ".join(parts)

    def paired_description(self) -> str:
        return self.paired or "(not yet paired)"


class RecorderGate:
    """lockstep: a step's reading is published only when every expected recorder has
    acknowledged the step ``max_lag_steps`` before it (RecorderProgress), so a reliable
    recorder whose queue is deeper than the lag cannot lose a step."""

    def __init__(self, expected: int, max_lag_steps: int) -> None:
        self.expected = expected
        self.max_lag_steps = max_lag_steps
        self.acknowledged: dict[str, int] = {}

    def acknowledge(self, recorder: str, step_index: int) -> None:
        self.acknowledged[recorder] = max(self.acknowledged.get(recorder, -1), step_index)

    def allows(self, step_index: int) -> bool:
        """May the reading of ``step_index`` be published?"""
        if not self.expected or step_index <= self.max_lag_steps:
            return True
        if len(self.acknowledged) < self.expected:
            return False
        slowest = sorted(self.acknowledged.values())[-self.expected]
        return slowest >= step_index - self.max_lag_steps

    def lagging(self, step_index: int) -> str:
        return (
            f"step {step_index} held for the recorders (acknowledged: {self.describe()}; "
            f"expected {self.expected}, max lag {self.max_lag_steps} steps)"
        )

    def describe(self) -> str:
        return ", ".join(f"{name}={step}" for name, step in self.acknowledged.items()) or "none"
