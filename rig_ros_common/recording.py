"""What a recording of the loop holds and what it lost: step gaps per topic and run.

Pure (no rclpy): the recorder node (rig_ros.recorder), ``rigctl record --recover`` and
the tests count the same way. Every loop message carries ``run_id`` and its step
(``step_index`` on /rig/sensors and /rig/state, ``answers_step_index`` on the answers), so
a missing message shows as a gap in the steps of its topic:

- a step more than one past the newest of its run is a drop of the steps in between;
- the same step again is a repeat (lock-step rig_sim re-sends a reading it waits on);
- a step below the newest is out of order (not a drop: nothing is missing);
- a different run_id starts (or resumes) that run's own count: a restarted rig_sim is a
  new run, not a gap. run_id 0 (a rig_sim older than the run_id field) going back in
  steps is taken as a restart too.

The first step seen of a run is where the recording of that run starts, not a drop:
a recorder that joins a running loop has simply not been there before.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field

import numpy as np

# The loop's message types and the field naming the step each message belongs to.
LOOP_STEP_FIELDS = {
    "roller_rig_msgs/msg/RigSensors": "step_index",
    "roller_rig_msgs/msg/RigState": "step_index",
    "roller_rig_msgs/msg/DamperCurrent": "answers_step_index",
    "roller_rig_msgs/msg/DamperForce": "answers_step_index",
}
METADATA_NAME = "roller_rig.recording"

# CDR encapsulation (first 2 bytes, big-endian id) → (byte order, largest alignment):
# XCDR1 aligns 8-byte fields to 8, XCDR2's plain encoding to 4 (OMG XTypes 1.3, 7.4.3).
_ENCAPSULATIONS = {0x0000: (">", 8), 0x0001: ("<", 8), 0x0006: (">", 4), 0x0007: ("<", 4)}


def loop_step_of_cdr(data: bytes) -> tuple[int, int]:
    """(run_id, step) of a serialized loop message, read straight from its CDR bytes.

    All four loop types begin ``std_msgs/Header header, uint64 run_id, uint64 <step>``
    (msgs/msg/*.msg), so the recorder never has to deserialize a message it only stores:
    that is what lets it keep up with a 1 kHz loop. ValueError for an encapsulation this
    does not know or a message too short to hold the fields (the caller deserializes).
    """
    order, _align, offset = _run_id_offset(data)
    run_id, step = struct.unpack_from(order + "QQ", data, _BODY + offset)
    return run_id, step


_BODY = 4  # offsets align relative to the end of the encapsulation header


def _run_id_offset(data: bytes) -> tuple[str, int, int]:
    """(byte order, largest alignment, offset of run_id from the body) of a loop message."""
    if len(data) < 16:
        raise ValueError(f"{len(data)} bytes: too short for a loop message")
    kind = (data[0] << 8) | data[1]
    if kind not in _ENCAPSULATIONS:
        raise ValueError(f"CDR encapsulation 0x{kind:04x} not handled")
    order, max_align = _ENCAPSULATIONS[kind]
    (name_length,) = struct.unpack_from(order + "I", data, _BODY + 8)  # header.frame_id
    offset = 12 + name_length
    offset += -offset % min(8, max_align)
    if _BODY + offset + 16 > len(data):
        raise ValueError(f"{len(data)} bytes: too short for run_id and step")
    return order, max_align, offset


def damper_force_of_cdr(data: bytes) -> tuple[int, int, np.ndarray, bool]:
    """(run_id, answers_step_index, force [N], watchdog_active) of a serialized
    DamperForce (msgs/msg/DamperForce.msg: header, run_id, answers_step_index, string[]
    damper_names, float64[] force, float64[] coil_current, bool watchdog_active), read
    from its CDR bytes (test_loop_rules checks it against rclpy's serializer): rig_sim
    checks a force's content and sequence without deserialising it, so a flood of bad
    forces costs microseconds each (issue 15, item 6). ValueError if the bytes do not
    hold such a message."""
    order, max_align, offset = _run_id_offset(data)
    run_id, step = struct.unpack_from(order + "QQ", data, _BODY + offset)
    position = _after_string_sequence(data, order, offset + 16)  # damper_names
    force, position = _float64_sequence(data, order, max_align, position)
    _coil, position = _float64_sequence(data, order, max_align, position)
    if _BODY + position >= len(data):
        raise ValueError(f"{len(data)} bytes: too short for watchdog_active")
    return run_id, step, force, bool(data[_BODY + position])


def _after_string_sequence(data: bytes, order: str, position: int) -> int:
    """The position after a string[] at ``position`` (from the body)."""
    position += -position % 4
    (count,) = struct.unpack_from(order + "I", data, _BODY + position)
    position += 4
    for _ in range(count):
        position += -position % 4
        (length,) = struct.unpack_from(order + "I", data, _BODY + position)
        position += 4 + length  # the length counts the terminating NUL
    return position


def _float64_sequence(data: bytes, order: str, max_align: int, position: int):
    """A float64[] at ``position`` (from the body) and the position after it."""
    position += -position % 4
    (count,) = struct.unpack_from(order + "I", data, _BODY + position)
    position += 4
    if count:  # an empty sequence is not aligned (measured on the Jazzy typesupport)
        position += -position % min(8, max_align)
    end = position + 8 * count
    if _BODY + end > len(data):
        raise ValueError(f"{len(data)} bytes: too short for {count} float64")
    values = np.frombuffer(data, dtype=order + "f8", count=count, offset=_BODY + position)
    return values.astype(np.float64), end  # a native-order copy: the bytes are not kept


@dataclass
class RunSteps:
    """The steps of one topic seen from one run."""

    run_id: int
    first_step: int
    last_step: int
    messages: int = 1
    drops: int = 0
    repeats: int = 0
    out_of_order: int = 0

    @property
    def steps(self) -> int:
        """Distinct steps held (repeats and out-of-order re-sends not counted twice)."""
        return self.messages - self.repeats - self.out_of_order

    def as_dict(self, topic: str) -> dict:
        return {
            "topic": topic,
            "run_id": self.run_id,
            "first_step": self.first_step,
            "last_step": self.last_step,
            "steps": self.steps,
            "drops": self.drops,
            "repeats": self.repeats,
            "out_of_order": self.out_of_order,
        }


@dataclass
class TopicSteps:
    """Step bookkeeping of one loop topic over a whole recording (module docstring)."""

    runs: list[RunSteps] = field(default_factory=list)

    def observe(self, run_id: int, step: int) -> int:
        """Count one message; returns how many steps it shows were dropped (0 mostly)."""
        run = self._run(run_id, step)
        if run is None:
            return 0
        run.messages += 1
        if step > run.last_step + 1:
            dropped = step - run.last_step - 1
            run.drops += dropped
            run.last_step = step
            return dropped
        if step == run.last_step + 1:
            run.last_step = step
        elif step == run.last_step:
            run.repeats += 1
        else:
            run.out_of_order += 1
        return 0

    def _run(self, run_id: int, step: int) -> RunSteps | None:
        """The run a message belongs to; None when the message starts one (counted)."""
        current = self.runs[-1] if self.runs else None
        if current is not None and current.run_id == run_id:
            if not (run_id == 0 and step < current.last_step):
                return current
        elif run_id != 0:
            for run in reversed(self.runs):  # two rigs interleaving: each keeps its own count
                if run.run_id == run_id:
                    self.runs.remove(run)
                    self.runs.append(run)
                    return run
        self.runs.append(RunSteps(run_id, step, step))
        return None

    @property
    def messages(self) -> int:
        return sum(run.messages for run in self.runs)

    @property
    def steps(self) -> int:
        return sum(run.steps for run in self.runs)

    @property
    def drops(self) -> int:
        return sum(run.drops for run in self.runs)

    @property
    def repeats(self) -> int:
        return sum(run.repeats for run in self.runs)

    def newest(self) -> RunSteps | None:
        return self.runs[-1] if self.runs else None


class RecordingTally:
    """Steps and drops of every loop topic of a recording: the end-of-run line, the
    /diagnostics values and the MCAP metadata all come from here."""

    def __init__(self) -> None:
        self.topics: dict[str, TopicSteps] = {}
        self.other_messages: dict[str, int] = {}  # topics without steps (/clock, /diagnostics)

    def observe(self, topic: str, run_id: int, step: int) -> int:
        """Count a loop message; returns the steps it shows dropped."""
        steps = self.topics.get(topic)
        if steps is None:
            steps = self.topics[topic] = TopicSteps()
        return steps.observe(run_id, step)

    def observe_other(self, topic: str) -> None:
        self.other_messages[topic] = self.other_messages.get(topic, 0) + 1

    @property
    def drops(self) -> int:
        return sum(steps.drops for steps in self.topics.values())

    def run_ids(self) -> list[int]:
        seen: list[int] = []
        for steps in self.topics.values():
            for run in steps.runs:
                if run.run_id not in seen:
                    seen.append(run.run_id)
        return seen

    def summary_line(self) -> str:
        """One line for the end of a recording: drops per topic and the runs seen."""
        if not self.topics:
            return "recorded no loop messages (no step counted)"
        parts = []
        for topic, steps in sorted(self.topics.items()):
            first, last = steps.runs[0].first_step, steps.runs[-1].last_step
            parts.append(f"{topic} {steps.drops} of {steps.steps + steps.drops} ({first}..{last})")
        runs = self.run_ids()
        run_text = f"{len(runs)} run{'s' if len(runs) != 1 else ''} ({', '.join(map(str, runs))})"
        verdict = "no step dropped" if self.drops == 0 else f"DROPPED {self.drops} steps"
        return f"{verdict}: {'; '.join(parts)}; {run_text}"

    def diagnostic_values(self) -> dict[str, str]:
        values: dict[str, str] = {"drops": str(self.drops), "runs": str(len(self.run_ids()))}
        for topic, steps in sorted(self.topics.items()):
            newest = steps.newest()
            values[f"{topic} steps"] = str(steps.steps)
            values[f"{topic} drops"] = str(steps.drops)
            values[f"{topic} last_step"] = str(newest.last_step if newest else -1)
        return values

    def metadata(self, *, complete: bool, recorder: str = "") -> dict[str, str]:
        """The MCAP metadata record (name METADATA_NAME): str → str, as MCAP wants it.

        ``complete`` is "false" in the provisional record a running recorder keeps at the
        file's end and in a recovered file: the counts then cover what the file holds.
        """
        values = {
            "complete": "true" if complete else "false",
            "recorder": recorder,
            "run_ids": ",".join(map(str, self.run_ids())),
            "drops": str(self.drops),
        }
        for topic, steps in sorted(self.topics.items()):
            values[f"{topic}.messages"] = str(steps.messages)
            values[f"{topic}.steps"] = str(steps.steps)
            values[f"{topic}.drops"] = str(steps.drops)
            values[f"{topic}.repeats"] = str(steps.repeats)
            values[f"{topic}.first_step"] = str(steps.runs[0].first_step)
            values[f"{topic}.last_step"] = str(steps.runs[-1].last_step)
        for topic, count in sorted(self.other_messages.items()):
            values[f"{topic}.messages"] = str(count)
        values["runs"] = json.dumps(
            [
                run.as_dict(topic)
                for topic, steps in sorted(self.topics.items())
                for run in steps.runs
            ]
        )
        return values


class Acknowledger:
    """The step a lock-step recorder may acknowledge (RecorderProgress.step_index): the
    newest step whose /rig/sensors is written and, once /rig/state has come in this run,
    whose state is written too. rig_sim may publish /rig/state only every N steps
    (``state_publish_every``): the stride between the two newest states stands for N, so
    a state at step s covers the steps up to s + N - 1.
    """

    def __init__(self) -> None:
        self.run_id = 0
        self.sensors_step = -1
        self.state_run_id = 0
        self.state_step = -1
        self.state_stride = 1

    def on_sensors(self, run_id: int, step: int) -> None:
        if run_id != self.run_id or step < self.sensors_step - 1:  # new run (or a restart)
            self.run_id, self.sensors_step = run_id, step
        else:
            self.sensors_step = max(self.sensors_step, step)

    def on_state(self, run_id: int, step: int) -> None:
        if run_id != self.state_run_id or step < self.state_step:
            self.state_run_id, self.state_step, self.state_stride = run_id, step, 1
        elif step > self.state_step:
            self.state_stride = step - self.state_step
            self.state_step = step

    def acknowledged(self) -> tuple[int, int] | None:
        """(run_id, step) to acknowledge; None before the first reading."""
        if self.sensors_step < 0:
            return None
        step = self.sensors_step
        if self.state_run_id == self.run_id and self.state_step >= 0:
            step = min(step, self.state_step + self.state_stride - 1)
        return self.run_id, step
