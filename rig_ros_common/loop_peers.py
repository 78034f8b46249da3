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
    """The publishers of /rig/damper_force and /rig/sensors, and who should not be one.

    The paired driver is kept by its endpoint GID: the graph can list an endpoint before
    its node's name is discovered (then shown as "(name not yet discovered)"), and a
    pairing by name once made the real driver look foreign."""

    def __init__(self, paired_driver: str, own_name: str, force_topic: str) -> None:
        self.configured = paired_driver
        self.own_name = own_name
        self.force_topic = force_topic
        self.paired_gid = ""
        self.paired_name = paired_driver
        self.foreign_forces: list[str] = []
        self.foreign_rigs: list[str] = []

    def paired_present(self, force_publishers: Iterable) -> bool:
        """A driver named by paired_driver is among the publishers (true if none is named):
        a lockstep start waits for it."""
        return not self.configured or any(
            endpoint_name(info) == self.configured for info in force_publishers
        )

    def update(
        self, force_publishers: Iterable, sensors_publishers: Iterable = (), *, pair: bool = True
    ) -> None:
        """Take the graph's publishers; with ``pair`` (the run has started) the paired
        driver is chosen if it is not yet: the one paired_driver names, else the sole one."""
        forces = [(endpoint_gid(info), _shown_name(info)) for info in force_publishers]
        if pair and not self.paired_gid:
            chosen = [
                (gid, name)
                for gid, name in forces
                if (name == self.configured if self.configured else len(forces) == 1)
            ]
            if chosen:
                self.paired_gid, self.paired_name = chosen[0]
        if self.paired_gid:
            names = dict(forces)
            if names.get(self.paired_gid, "").startswith("/"):
                self.paired_name = names[self.paired_gid]  # the name arrived later
        unpaired = [(gid, name) for gid, name in forces if gid != self.paired_gid]
        if not self.paired_gid and len(forces) < 2:
            unpaired = []  # nothing to tell apart yet
        self.foreign_forces = [f"{name} (GID {gid})" for gid, name in unpaired]
        self.foreign_rigs = [
            f"{_shown_name(info)} (GID {endpoint_gid(info)})"
            for info in sensors_publishers
            if endpoint_name(info) != self.own_name
        ]

    def refusal(self) -> str:
        """(lockstep start) why the run must not start, or '': more than one force publisher
        and none named by paired_driver (a named one makes the others ERRORs only)."""
        if self.foreign_forces and not self.configured:
            return (
                f"refusing to start: {self.force_topic} has more than one publisher and "
                f"paired_driver names none: {', '.join(self.foreign_forces)}"
            )
        return ""

    def intruders(self) -> str:
        """'' or the ERROR text naming every publisher that should not be there."""
        parts = []
        if self.foreign_forces:
            parts.append(
                f"foreign publisher on {self.force_topic} (paired: "
                f"{self.paired_description()}): " + ", ".join(self.foreign_forces)
            )
        if self.foreign_rigs:
            parts.append("another rig publishes the sensors: " + ", ".join(self.foreign_rigs))
        return "; ".join(parts)

    def paired_description(self) -> str:
        if not self.paired_gid:
            return "(not yet paired)"
        return f"{self.paired_name} (GID {self.paired_gid})"


def _shown_name(info) -> str:
    return endpoint_name(info) if name_known(info) else "(name not yet discovered)"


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
