"""The verdicts of ``rigctl hil-check``: is a substitute node honouring docs/hil.md?

Pure logic, no rclpy: the ROS side (rig_ros/hil_check_ros.py) records what a monitor
node saw on the loop topics, each message with its arrival time at the monitor
(monotonic wall clock [s]), and hands the records here. Everything here is unit-tested
on hand-made records (test/unit/test_hil_check.py).

The handshake is judged per step of the readings (/rig/sensors) and per answer (the
commands on /rig/damper_current_cmd or the forces on /rig/damper_force, whichever the
substitute sends, or the project's answers to a substitute rig):

- every step answered once, or again with the same values (idempotent repeats, the
  answer to rig_sim's re-sent pending step), with the reading's run_id;
- an answer naming a step other than the newest reading is named as such (the
  classic off-by-one: "controller answered step k-1 to sensors of step k");
- answer latency (answer arrival - arrival of the reading it names) against the
  control period;
- values finite, within the documented limits, arrays of the right length.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

ROLES = ("damper_ctrl", "current_driver", "rig_sim")
# What each role publishes, and the answer it is judged on.
ANSWER_TOPIC = {"damper_ctrl": "commands", "current_driver": "forces", "rig_sim": "forces"}
ROLE_WORD = {"damper_ctrl": "controller", "current_driver": "driver", "rig_sim": "loop"}

# Documented limits a reading must respect (docs/hil.md, "Value limits"): far beyond what
# a vehicle on the rollers does (seed 000 §7.3: hunting bogie frames at 10-13 g), so only a
# broken rig trips them.
MAX_ACCEL_MPS2 = 500.0
MAX_STROKE_M = 0.2
MAX_STROKE_RATE_MPS = 5.0


@dataclass(frozen=True)
class Reading:
    """A /rig/sensors message as the monitor saw it."""

    t_s: float
    run_id: int
    step: int
    bogie_accel: tuple[float, ...]
    carbody_accel: tuple[float, ...]
    stroke: tuple[float, ...]
    stroke_rate: tuple[float, ...]
    damper_names: tuple[str, ...] = ()
    sent_s: float | None = None  # the publisher's source timestamp (system clock), if known


@dataclass(frozen=True)
class Answer:
    """A command (values: current [A]) or a force (values: force [N], extra: coil current)."""

    t_s: float
    run_id: int
    step: int
    values: tuple[float, ...]
    extra: tuple[float, ...] = ()
    mode: str = ""
    watchdog_active: bool = False
    damper_names: tuple[str, ...] = ()
    sent_s: float | None = None  # the publisher's source timestamp (system clock), if known


@dataclass
class Finding:
    """One check's verdict: passed (True), violated (False) or skipped (None), and why."""

    check: str
    passed: bool | None
    detail: str


@dataclass
class Limits:
    """What the values are checked against (from the project nodes' parameters)."""

    n_dampers: int = 4
    max_current_a: float = 1.5
    max_damper_force_n: float = 1.0e5
    command_modes: frozenset[str] = frozenset()


@dataclass
class Latency:
    """Answer latency [s] against the control period."""

    samples_s: list[float] = field(default_factory=list)

    def summary(self, period_s: float) -> str:
        if not self.samples_s:
            return "no answers timed"
        ms = np.asarray(self.samples_s) * 1e3
        p50, p90, p99, worst = np.percentile(ms, [50, 90, 99, 100])
        late = float(np.mean(ms > period_s * 1e3))
        return (
            f"{len(ms)} answers: p50 {p50:.3f} ms, p90 {p90:.3f} ms, p99 {p99:.3f} ms, max "
            f"{worst:.3f} ms; {100 * late:.1f} % later than one control period "
            f"({period_s * 1e3:g} ms)"
        )

    def late_fraction(self, period_s: float) -> float:
        return float(np.mean(np.asarray(self.samples_s) > period_s)) if self.samples_s else 0.0


def when(message: Reading | Answer) -> float:
    """When a message was sent (its source timestamp) if known, else when it arrived: the
    monitor takes its topics one message at a time, so under load its arrival times lag
    and reorder, while the publishers' own timestamps order a reading and its answer."""
    return message.t_s if message.sent_s is None else message.sent_s


def first_arrivals(readings: Iterable[Reading]) -> dict[int, Reading]:
    """Each step's first reading (re-sent pending steps arrive again: the first counts)."""
    out: dict[int, Reading] = {}
    for reading in readings:
        out.setdefault(reading.step, reading)
    return out


def check_handshake(
    readings: Sequence[Reading],
    answers: Sequence[Answer],
    *,
    who: str,
    asker: str = "sensors",
    lockstep: bool,
    stalled: bool = False,
) -> tuple[list[Finding], Latency]:
    """Run identity, step indices, duplicates and latency of ``answers`` to ``readings``
    (both in arrival order at the monitor). ``who`` names the answering node in the
    findings ("controller", "driver"). ``stalled``: the loop stopped advancing (else its
    newest step may still be awaiting its answer when the run was cut).

    The monitor's own queues can lose a message under load, so "unanswered" is only
    claimed where the loop shows it: in lock-step a step whose answer the monitor missed
    was still answered if the rig moved on to the next step."""
    findings: list[Finding] = []
    latency = Latency()
    if not readings:
        return [Finding("handshake", False, f"no /rig/{asker} reading seen at all")], latency
    if not answers:
        return [
            Finding(
                "handshake",
                False,
                f"{who} silent: no answer to any of {len(readings)} "
                f"readings (first step {readings[0].step})",
            )
        ], latency
    run_ids = {r.run_id for r in readings}
    run_id = readings[-1].run_id
    first = first_arrivals(r for r in readings if r.run_id == run_id)

    # run identity
    zero = [a for a in answers if a.run_id == 0]
    other = [a for a in answers if a.run_id not in (0, run_id) and a.run_id not in run_ids]
    if zero:
        findings.append(
            Finding(
                "run_id",
                False,
                f"{who}: {len(zero)} of {len(answers)} answers "
                "carry run_id 0 (echo RigSensors.run_id)",
            )
        )
    elif other:
        findings.append(
            Finding(
                "run_id",
                False,
                f"{who}: {len(other)} answers carry run_id "
                f"{other[0].run_id}, not the reading's {run_id}",
            )
        )
    else:
        findings.append(Finding("run_id", True, f"every answer echoes run_id {run_id}"))

    # step indices, duplicates, latency: answers are matched against the readings that had
    # arrived before them (the monitor's own view; its queues are deep enough to keep all)
    ours = [a for a in answers if a.run_id == run_id]
    by_time = sorted(first.values(), key=when)
    steps_seen = sorted(first)
    window_end_s = max(when(r) for r in readings if r.run_id == run_id)
    answered: dict[int, Answer] = {}
    unknown: list[Answer] = []
    behind: list[tuple[int, int]] = []  # (answered step, newest reading step) first answers
    non_idempotent: list[tuple[int, Answer, Answer]] = []
    duplicates = 0
    i = 0
    newest = -1
    for answer in ours:
        while i < len(by_time) and when(by_time[i]) <= when(answer):
            newest = max(newest, by_time[i].step)
            i += 1
        if answer.step not in first:
            # before the window: it answers an older reading; inside it: the monitor lost
            # that reading; after the newest reading was sent: the next reading is still on
            # its way to the monitor. Only a step past every reading, sent while the newest
            # reading was already out, names none.
            if answer.step > steps_seen[-1] and when(answer) <= window_end_s:
                unknown.append(answer)
            continue
        if answer.step in answered:
            duplicates += 1
            previous = answered[answer.step]
            if not _same(previous.values, answer.values):
                non_idempotent.append((answer.step, previous, answer))
            continue
        answered[answer.step] = answer
        if answer.step < newest:
            behind.append((answer.step, newest))
        latency.samples_s.append(max(when(answer) - when(first[answer.step]), 0.0))

    if unknown:
        a = unknown[0]
        near = min(first, key=lambda s: abs(s - a.step))
        findings.append(
            Finding(
                "step index",
                False,
                f"{who} answered step {a.step}, which no "
                f"reading named (nearest reading: step {near}); {len(unknown)} "
                "such answers",
            )
        )
    steps = sorted(first)
    candidates = steps if stalled else steps[:-1]
    unanswered = [s for s in candidates if s not in answered and s + 1 not in first]
    off_by_one = [(k, n) for k, n in behind if n == k + 1]
    if lockstep and unanswered:
        k = unanswered[0]
        late_names = [a for a in ours if a.step == k - 1 and when(a) > when(first[k])]
        if late_names:
            findings.append(
                Finding(
                    "step index",
                    False,
                    f"{who} answered step {k - 1} to sensors of step {k} (step {k} never answered)",
                )
            )
        else:
            findings.append(
                Finding(
                    "handshake",
                    False,
                    f"{who}: step {k} never answered ({len(unanswered)} steps unanswered)",
                )
            )
    elif not lockstep and len(off_by_one) > 0.5 * max(len(answered), 1):
        k, n = off_by_one[len(off_by_one) // 2]
        findings.append(
            Finding(
                "step index",
                False,
                f"{who} answered step {k} to sensors of "
                f"step {n} in {len(off_by_one)} of {len(answered)} answers (an "
                "off-by-one index, or answers a whole period late)",
            )
        )
    elif not unknown:
        findings.append(
            Finding(
                "step index",
                True,
                f"{len(answered)} of {len(steps)} steps "
                "answered, each naming the step of its reading",
            )
        )
    if non_idempotent:
        k, a, b = non_idempotent[0]
        findings.append(
            Finding(
                "idempotence",
                False,
                f"{who} answered step {k} twice with "
                f"different values ({_short(a.values)} then {_short(b.values)}): "
                "a repeated reading must get the same answer",
            )
        )
    else:
        findings.append(
            Finding("idempotence", True, f"{duplicates} repeated answers, all identical")
        )
    return findings, latency


def _same(a: Sequence[float], b: Sequence[float]) -> bool:
    return len(a) == len(b) and all(
        x == y or (x != x and y != y) for x, y in zip(a, b, strict=False)
    )


def _short(values: Sequence[float]) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in values[:4]) + (", ...]" if len(values) > 4 else "]")


def check_latency(
    latency: Latency, period_s: float, *, lockstep: bool, max_late_fraction: float
) -> Finding:
    """Real time: at most ``max_late_fraction`` of the answers later than one period (the
    force of step k must be in before step k+1 to act with one period of delay). Lock-step
    waits for every answer: the latency only sets the loop's speed, reported, not judged."""
    text = latency.summary(period_s)
    if lockstep or not latency.samples_s:
        return Finding("latency", None if not latency.samples_s else True, text)
    late = latency.late_fraction(period_s)
    return Finding(
        "latency",
        late <= max_late_fraction,
        text
        + (
            ""
            if late <= max_late_fraction
            else f": above the allowed {100 * max_late_fraction:.0f} %"
        ),
    )


def check_commands(commands: Sequence[Answer], limits: Limits) -> Finding:
    """Currents finite, in [0, max_current_a], one per damper; mode documented."""
    for c in commands:
        problem = _array_problem("current", c.values, limits.n_dampers)
        if problem is None and any(v < 0.0 or v > limits.max_current_a for v in c.values):
            problem = f"current {_short(c.values)} outside [0, {limits.max_current_a}] A"
        if problem is None and limits.command_modes and c.mode not in limits.command_modes:
            problem = f"mode {c.mode!r} is not a documented mode (DamperCurrent.msg)"
        if problem:
            return Finding("values", False, f"controller, step {c.step}: {problem}")
    return Finding(
        "values",
        True,
        f"{len(commands)} commands: {limits.n_dampers} finite currents "
        f"in [0, {limits.max_current_a}] A, documented modes",
    )


def check_forces(forces: Sequence[Answer], limits: Limits) -> Finding:
    """Forces finite and |F| <= max_damper_force_n; coil currents finite in [0, max]."""
    for f in forces:
        problem = _array_problem("force", f.values, limits.n_dampers) or _array_problem(
            "coil_current", f.extra, limits.n_dampers
        )
        if problem is None and any(abs(v) > limits.max_damper_force_n for v in f.values):
            problem = f"force {_short(f.values)} beyond ±{limits.max_damper_force_n:g} N"
        if problem is None and any(v < -1e-9 or v > 1.05 * limits.max_current_a for v in f.extra):
            problem = f"coil_current {_short(f.extra)} outside [0, {limits.max_current_a}] A"
        if problem:
            return Finding("values", False, f"driver, step {f.step}: {problem}")
    return Finding(
        "values",
        True,
        f"{len(forces)} forces: {limits.n_dampers} finite values "
        f"within ±{limits.max_damper_force_n:g} N, coil currents in range",
    )


def check_readings(
    readings: Sequence[Reading], limits: Limits, *, lockstep: bool, forces: Sequence[Answer] = ()
) -> list[Finding]:
    """A substitute rig's readings: one non-zero run_id, steps 0, 1, 2, ... (repeats
    allowed), array lengths and limits; in lock-step, step k+1 only after force k."""
    if not readings:
        return [Finding("readings", False, "rig silent: no /rig/sensors reading")]
    findings = []
    run_ids = {r.run_id for r in readings}
    if 0 in run_ids:
        findings.append(
            Finding("run_id", False, "rig: readings with run_id 0 (pick a random non-zero run_id)")
        )
    elif len(run_ids) > 1:
        findings.append(Finding("run_id", False, f"rig: {len(run_ids)} run_ids in one run"))
    else:
        findings.append(Finding("run_id", True, f"one run, run_id {readings[0].run_id}"))
    problem = None
    n = limits.n_dampers
    for r in readings:
        problem = (
            _array_problem("bogie_frame_lateral_accel", r.bogie_accel, n)
            or _array_problem("carbody_lateral_accel", r.carbody_accel, 3)
            or _array_problem("damper_stroke", r.stroke, n)
            or _array_problem("damper_stroke_rate", r.stroke_rate, n)
            or _beyond("acceleration", (*r.bogie_accel, *r.carbody_accel), MAX_ACCEL_MPS2, "m/s^2")
            or _beyond("damper_stroke", r.stroke, MAX_STROKE_M, "m")
            or _beyond("damper_stroke_rate", r.stroke_rate, MAX_STROKE_RATE_MPS, "m/s")
        )
        if problem:
            findings.append(Finding("values", False, f"rig, step {r.step}: {problem}"))
            break
    else:
        findings.append(
            Finding(
                "values", True, f"{len(readings)} readings: array lengths and limits as documented"
            )
        )
    steps = sorted(first_arrivals(readings))
    gaps = [(a, b) for a, b in zip(steps, steps[1:], strict=False) if b != a + 1]
    if lockstep and gaps:
        a, b = gaps[0]
        findings.append(Finding("step sequence", False, f"rig jumped from step {a} to {b}"))
    elif lockstep:
        force_at = {}
        for f in forces:
            force_at.setdefault(f.step, when(f))
        first = first_arrivals(readings)
        # Arrival order at the monitor is not causal (each publisher's delay is its own), so
        # one early reading proves nothing; a rig that does not wait shows it on most steps.
        paired = [k for k in steps[1:] if k - 1 in force_at]
        early = [k for k in paired if when(first[k]) < force_at[k - 1]]
        if paired and len(early) > 0.5 * len(paired):
            findings.append(
                Finding(
                    "step sequence",
                    False,
                    f"rig published step {early[0]} before the force answering step "
                    f"{early[0] - 1} arrived, and so on for {len(early)} of {len(paired)} "
                    "steps: it does not wait for the forces",
                )
            )
        else:
            findings.append(
                Finding(
                    "step sequence",
                    True,
                    f"steps {steps[0]}..{steps[-1]} in order; {len(early)} of {len(paired)} "
                    "readings reached the monitor before the previous force (delivery order)",
                )
            )
    else:
        findings.append(
            Finding(
                "step sequence",
                True,
                f"steps {steps[0]}..{steps[-1]}, {len(gaps)} gaps (real time may skip)",
            )
        )
    return findings


def _array_problem(name: str, values: Sequence[float], n: int) -> str | None:
    if len(values) != n:
        return f"{name} has {len(values)} values, expected {n}"
    if not all(math.isfinite(v) for v in values):
        return f"{name} {_short(values)} is not finite"
    return None


def _beyond(name: str, values: Sequence[float], bound: float, unit: str) -> str | None:
    if any(abs(v) > bound for v in values):
        return f"{name} {_short(values)} beyond ±{bound:g} {unit}"
    return None


@dataclass(frozen=True)
class QosEndpoint:
    """One endpoint of a loop topic as the ROS graph shows it (strings, no rclpy types)."""

    topic: str
    node: str  # fully qualified node name
    kind: str  # "publisher" | "subscription"
    reliability: str  # "reliable" | "best_effort"
    durability: str  # "volatile" | "transient_local"
    depth: int


def check_qos(endpoints: Iterable[QosEndpoint], events: Sequence[str] = ()) -> Finding:
    """Each endpoint against the contract (reliable, volatile, keep last >= 10 on the loop
    topics): a best-effort publisher is incompatible with the loop's reliable
    subscriptions; a transient-local subscription with its volatile publishers. A
    best-effort subscription or a depth under 10 is compatible but can lose steps.
    ``events``: incompatible-QoS events the monitor's own endpoints raised."""
    problems, notes = [], []
    for e in endpoints:
        where = f"{e.kind} {e.node} on {e.topic}"
        if e.kind == "publisher" and e.reliability == "best_effort":
            problems.append(
                f"{where}: best_effort, incompatible with the loop's reliable "
                "subscriptions (nothing it sends arrives)"
            )
        if e.kind == "subscription" and e.durability == "transient_local":
            problems.append(
                f"{where}: transient_local, incompatible with the loop's volatile "
                "publishers (it receives nothing)"
            )
        if e.kind == "subscription" and e.reliability == "best_effort":
            notes.append(f"{where}: best_effort, compatible but can lose steps")
        if 0 < e.depth < 10:
            notes.append(f"{where}: depth {e.depth} < 10, can drop a burst")
    problems += [f"incompatible QoS event: {event}" for event in events]
    if problems:
        return Finding("qos", False, "; ".join(problems + notes))
    return Finding(
        "qos",
        True,
        "; ".join(notes)
        if notes
        else "every endpoint of the loop topics is reliable and volatile, as the contract",
    )


def check_watchdog(
    forces_after_stop: Sequence[Answer],
    max_current_a: float,
    *,
    who: str,
    stopped: str,
    within_s: float,
    stop_t_s: float,
) -> Finding:
    """After ``stopped`` fell silent the driver (``who``) must set watchdog_active and take
    its coil currents to ~0 A (passive-off) within ``within_s`` of wall time."""
    tripped = [f for f in forces_after_stop if f.watchdog_active]
    if not tripped:
        return Finding(
            "fail-safe",
            False,
            f"{who}: no force with watchdog_active in "
            f"{within_s:g} s after {stopped} stopped ({len(forces_after_stop)} forces)",
        )
    t_trip = tripped[0].t_s - stop_t_s
    settled = [f for f in tripped if f.extra and max(f.extra) <= 0.02 * max_current_a]
    if not settled:
        return Finding(
            "fail-safe",
            False,
            f"{who}: watchdog_active after {t_trip:.3f} s, but the "
            f"coil currents stayed at {_short(tripped[-1].extra)} A",
        )
    return Finding(
        "fail-safe",
        True,
        f"{who}: watchdog_active {t_trip:.3f} s after {stopped} "
        f"stopped, coils at <= 2 % of {max_current_a} A "
        f"{settled[0].t_s - stop_t_s:.3f} s after",
    )


def verdict(findings: Sequence[Finding]) -> int:
    """0 if nothing was violated, else 1."""
    return 1 if any(f.passed is False for f in findings) else 0


def markdown_report(
    title: str, facts: Sequence[tuple[str, str]], findings: Sequence[Finding]
) -> str:
    """The short report: what ran, then one row per check."""
    mark = {True: "PASS", False: "FAIL", None: "skip"}
    lines = [f"# {title}", ""]
    lines += [f"- {k}: {v}" for k, v in facts]
    lines += ["", "| check | verdict | detail |", "|---|---|---|"]
    lines += [f"| {f.check} | {mark[f.passed]} | {f.detail.replace('|', '/')} |" for f in findings]
    status = "FAIL" if verdict(findings) else "PASS"
    lines += ["", f"**{status}**: {sum(f.passed is False for f in findings)} violation(s)", ""]
    return "\n".join(lines)
