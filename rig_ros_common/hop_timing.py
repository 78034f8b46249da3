"""Per-hop latency probe of the subscription lane, for the bench (issue 18, item 4).

With ``RIG_HOP_TIMING`` naming a directory, every process's SubscriptionLane stamps each
message it takes and, when it stops, writes one JSON file there: per subscribed topic, the
three stages of a hop in microseconds (min / p50 / p99 / max) and the count:

- ``delivery``: the publisher's write to this reader's reception (the DDS sample's
  source and received timestamps, both on the system clock, so comparable on one host);
- ``wait``: reception to the lane's take (the wait set's wake-up and the queue);
- ``callback``: the take to the callback's return, which includes the node's own publish
  of its answer where it answers from the callback (damper_ctrl, current_driver, relays).

The nodes and the bench's relays share the lane, so both sides of a comparison carry the
same probe (two clock reads and an append per message). Unset, the lane takes no stamps.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

ENV = "RIG_HOP_TIMING"
STAGES = ("delivery", "wait", "callback")


class HopProbe:
    """Stamps of the messages one process takes, per subscribed topic."""

    def __init__(self, directory: Path, process: str) -> None:
        self.path = Path(directory) / f"{process}-{os.getpid()}.json"
        self.process = process
        self._stamps: dict[str, list[tuple[int, int, int, int]]] = {}

    def record(self, topic: str, info: dict, taken_ns: int, done_ns: int) -> None:
        """One message: its sample's timestamps (``info`` from take_message) and the
        lane's clock (time.time_ns) after the take and after the callback."""
        stamps = self._stamps.get(topic)
        if stamps is None:
            stamps = self._stamps[topic] = []
        stamps.append((info["source_timestamp"], info["received_timestamp"], taken_ns, done_ns))

    def summary(self) -> dict:
        """{topic: {stage: {"min_us", "p50_us", "p99_us", "max_us"}, "count": n}}."""
        out = {}
        for topic, stamps in self._stamps.items():
            source, received, taken, done = np.asarray(stamps, dtype=np.int64).T
            stages = dict(
                zip(STAGES, (received - source, taken - received, done - taken), strict=True)
            )
            out[topic] = {"count": len(stamps)} | {
                stage: {
                    "min_us": float(ns.min()) / 1e3,
                    "p50_us": float(np.percentile(ns, 50)) / 1e3,
                    "p99_us": float(np.percentile(ns, 99)) / 1e3,
                    "max_us": float(ns.max()) / 1e3,
                }
                for stage, ns in stages.items()
            }
        return out

    def write(self) -> None:
        self.path.write_text(json.dumps({"process": self.process, "topics": self.summary()}))


def hop_probe(process: str) -> HopProbe | None:
    """The probe for this process if ``RIG_HOP_TIMING`` names a directory, else None."""
    directory = os.environ.get(ENV, "")
    return HopProbe(Path(directory), process) if directory else None


def read_probes(directory: Path) -> dict[str, dict]:
    """{process: {topic: summary}} of every probe file a run left in ``directory``."""
    out: dict[str, dict] = {}
    for path in sorted(Path(directory).glob("*.json")):
        record = json.loads(path.read_text())
        out[record["process"]] = record["topics"]
    return out
