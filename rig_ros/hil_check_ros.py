"""The ROS side of ``rigctl hil-check``: start the project's part of the loop, watch it
with the user's substitute in it, stop nodes on purpose, hand what was seen to the
pure verdicts of rig_ros/hil_check.py.

Run, for ``--replace NODE``:

1. the two project nodes that remain start as child processes (their parameters as
   rig_bringup composes them; rig_sim also waits for the monitor's /rig/sensors
   subscription), then the user's command (``-- USER_CMD ...``) if given, else the
   check waits for the user's node to appear;
2. the loop runs until ``steps`` steps are answered (or stalls, or rig_sim ends);
   handshake, latency, values and QoS are judged on what the monitor saw;
3. with a user command, the stop tests: a project node is stopped and the user's node
   must show its fail-safe, then the user's node is killed (SIGKILL, a crash) and the
   project's fail-safe is checked (docs/hil.md, "Fail-safe").
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from roller_rig_msgs.msg import DamperCurrent, DamperForce, RigSensors

from damper_ctrl.core.driver_station import COMMAND_MODES
from rig_common.resources import config_dir
from rig_loop.composition import NODES, STARTUP_EXCITATION, node_parameters, sensors_subscribers
from rig_ros import hil_check as hc
from rig_ros.bringup import write_parameter_file

MONITOR_QOS = QoSProfile(  # the contract's reliability and durability, a deep queue
    history=HistoryPolicy.KEEP_LAST,
    depth=5000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
LOOP_TOPICS = ("sensors", "damper_current_cmd", "damper_force")
# How long the project nodes may take to join the graph (a loaded 2-core machine has taken
# minutes with an empty kernel cache); only a node that never comes up waits this long.
GRAPH_CEILING_S = float(os.environ.get("RIG_TEST_STARTUP_S", "600"))


@dataclass
class Settings:
    replace: str
    mode: str = "lockstep"
    steps: int = 2000
    user_cmd: list[str] = field(default_factory=list)
    params_file: str = ""
    namespace: str = "/rig"
    control_period_s: float | None = None
    lockstep_timeout_s: float = 5.0
    startup_timeout_s: float = 60.0
    failsafe_wait_s: float = 15.0
    max_late_fraction: float = 0.5
    report: str = ""
    workdir: Path = Path(".")


class Monitor:
    """A node keeping every loop message with its arrival time (monotonic [s])."""

    def __init__(self, namespace: str) -> None:
        self.node = rclpy.create_node("hil_check_monitor", namespace=namespace)
        self.readings: list[hc.Reading] = []
        self.commands: list[hc.Answer] = []
        self.forces: list[hc.Answer] = []
        self.diagnostics: list[tuple[float, str, str, int, str, dict[str, str]]] = []
        self.qos_events: list[str] = []
        self.subscriptions: dict[str, object] = {}
        node = self.node
        for msg_type, topic, store in (
            (RigSensors, "sensors", self._reading),
            (DamperCurrent, "damper_current_cmd", self._command),
            (DamperForce, "damper_force", self._force),
        ):
            callbacks = SubscriptionEventCallbacks(
                incompatible_qos=lambda event, topic=topic: self.qos_events.append(
                    f"a publisher on {node.resolve_topic_name(topic)} offers QoS incompatible "
                    f"with the contract (policy {event.last_policy_kind}, "
                    f"{event.total_count} so far)"
                )
            )
            self.subscriptions[topic] = node.create_subscription(
                msg_type, topic, store, MONITOR_QOS, event_callbacks=callbacks
            )
        node.create_subscription(DiagnosticArray, "/diagnostics", self._diagnostics, MONITOR_QOS)

    def _reading(self, m: RigSensors, info) -> None:
        self.readings.append(
            hc.Reading(
                time.monotonic(),
                m.run_id,
                m.step_index,
                tuple(m.bogie_frame_lateral_accel),
                tuple(m.carbody_lateral_accel),
                tuple(m.damper_stroke),
                tuple(m.damper_stroke_rate),
                tuple(m.damper_names),
                _sent_s(info),
            )
        )

    def _command(self, m: DamperCurrent, info) -> None:
        self.commands.append(
            hc.Answer(
                time.monotonic(),
                m.run_id,
                m.answers_step_index,
                tuple(m.current),
                mode=m.mode,
                damper_names=tuple(m.damper_names),
                sent_s=_sent_s(info),
            )
        )

    def _force(self, m: DamperForce, info) -> None:
        self.forces.append(
            hc.Answer(
                time.monotonic(),
                m.run_id,
                m.answers_step_index,
                tuple(m.force),
                tuple(m.coil_current),
                watchdog_active=m.watchdog_active,
                damper_names=tuple(m.damper_names),
                sent_s=_sent_s(info),
            )
        )

    def _diagnostics(self, m: DiagnosticArray) -> None:
        now = time.monotonic()
        for s in m.status:
            values = {kv.key: kv.value for kv in s.values}
            self.diagnostics.append((now, s.hardware_id, s.name, s.level[0], s.message, values))

    def matched(self) -> bool:
        """Each loop topic has a publisher matched on this monitor's side (a loop can run
        hundreds of steps before a late match: what came before is not judged)."""
        return all(sub.get_publisher_count() >= 1 for sub in self.subscriptions.values())

    def since(self, t_s: float) -> None:
        """Forget what arrived before ``t_s``."""
        self.readings = [r for r in self.readings if r.t_s >= t_s]
        self.commands = [c for c in self.commands if c.t_s >= t_s]
        self.forces = [f for f in self.forces if f.t_s >= t_s]

    def spin_until(self, predicate, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            rclpy.spin_once(self.node, timeout_sec=0.02)
            if predicate():
                return True
        return bool(predicate())

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def node_names(self) -> set[str]:
        return {
            (ns.rstrip("/") + "/" + name) for name, ns in self.node.get_node_names_and_namespaces()
        }

    def endpoints(self, ignore: set[str]) -> list[hc.QosEndpoint]:
        """The loop topics' endpoints other than ``ignore`` (fully qualified node names)."""
        out = []
        for topic in LOOP_TOPICS:
            name = self.node.resolve_topic_name(topic)
            for kind, infos in (
                ("publisher", self.node.get_publishers_info_by_topic(name)),
                ("subscription", self.node.get_subscriptions_info_by_topic(name)),
            ):
                for info in infos:
                    who = info.node_namespace.rstrip("/") + "/" + info.node_name
                    if who in ignore:
                        continue
                    qos = info.qos_profile
                    out.append(
                        hc.QosEndpoint(
                            name,
                            who,
                            kind,
                            "best_effort"
                            if qos.reliability == ReliabilityPolicy.BEST_EFFORT
                            else "reliable",
                            "transient_local"
                            if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
                            else "volatile",
                            int(qos.depth),
                        )
                    )
        return out

    def errors_from(self, since_s: float, exclude: set[str] = frozenset()) -> list[tuple]:
        return [
            d for d in self.diagnostics if d[0] >= since_s and d[3] == 2 and d[1] not in exclude
        ]


def _sent_s(info) -> float | None:
    """A message's source timestamp [s, system clock] from rclpy's message info."""
    stamp = info.get("source_timestamp") if isinstance(info, dict) else None
    return stamp * 1e-9 if stamp else None


class Processes:
    """Child processes, each in its own process group (a user's shell command included)."""

    def __init__(self, env: dict[str, str]) -> None:
        self.env = env
        self.children: dict[str, subprocess.Popen] = {}

    def start(self, name: str, argv: list[str]) -> None:
        self.children[name] = subprocess.Popen(argv, env=self.env, process_group=0)

    def running(self, name: str) -> bool:
        child = self.children.get(name)
        return child is not None and child.poll() is None

    def code(self, name: str) -> int | None:
        return self.children[name].poll()

    def kill(self, name: str) -> None:
        """SIGKILL the whole process group: a crash, nothing of it lingers."""
        child = self.children[name]
        if child.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(child.pid, signal.SIGKILL)
        child.wait(timeout=30)

    def stop_all(self) -> None:
        for child in self.children.values():
            if child.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(child.pid, signal.SIGINT)
        for child in self.children.values():
            try:
                child.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(child.pid, signal.SIGKILL)
                child.wait()


def project_parameters(s: Settings) -> dict[str, dict[str, Any]]:
    """The remaining nodes' parameters: rig_bringup's, with the check's timeouts; rig_sim
    also waits for the monitor (one more /rig/sensors reader)."""

    started = tuple(n for n in NODES if n != s.replace)
    extra: dict[str, dict[str, Any]] = {
        "rig_sim": {
            "excitation": STARTUP_EXCITATION,  # moving signals: value checks mean something
            "sensors_subscribers": sensors_subscribers(started) + 1,
            "lockstep_timeout_s": s.lockstep_timeout_s,
            "startup_timeout_s": s.startup_timeout_s,
            "diagnostics_period_s": 0.2,
            "max_steps": 0,
        }
    }
    if s.control_period_s:
        for node in NODES:
            extra.setdefault(node, {})["control_period_s"] = s.control_period_s
    return node_parameters(s.params_file or config_dir() / "rig.yaml", s.mode, extra=extra)


def limits_from(values: dict[str, dict[str, Any]]) -> hc.Limits:

    rig = values["rig_sim"]
    return hc.Limits(
        n_dampers=int(values["current_driver"].get("n_dampers", 4)),
        max_current_a=float(values["current_driver"]["max_current_a"]),
        max_damper_force_n=float(rig.get("max_damper_force_n", hc.Limits.max_damper_force_n)),
        command_modes=frozenset(COMMAND_MODES),
    )


def run(s: Settings) -> tuple[list[hc.Finding], list[tuple[str, str]]]:
    """The whole check (module docstring); returns the findings and the facts of the run."""
    from ament_index_python.packages import get_package_prefix

    lockstep = s.mode == "lockstep"
    values = project_parameters(s)
    period = float(values["rig_sim"]["control_period_s"])
    limits = limits_from(values)
    params = write_parameter_file(values, s.workdir / "hil_check_parameters.yaml")
    lib = Path(get_package_prefix("roller_rig")) / "lib" / "roller_rig"
    ns = s.namespace.rstrip("/")
    project = tuple(n for n in NODES if n != s.replace)
    started_at = time.monotonic()
    facts = [
        ("replaced", s.replace),
        ("mode", s.mode),
        ("control period", f"{period * 1e3:g} ms"),
        ("project nodes", ", ".join(project)),
        ("user command", " ".join(s.user_cmd) if s.user_cmd else "(none: node started by hand)"),
        ("ROS_DOMAIN_ID", os.environ.get("ROS_DOMAIN_ID", "0")),
    ]
    findings: list[hc.Finding] = []
    procs = Processes(dict(os.environ, PYTHONUNBUFFERED="1"))
    rclpy.init()
    monitor = Monitor(s.namespace)
    try:
        for node in project:
            procs.start(
                node,
                [
                    str(lib / node),
                    "--ros-args",
                    "-r",
                    f"__ns:={s.namespace}",
                    "--params-file",
                    str(params),
                ],
            )
        ours = {f"{ns}/{n}" for n in project} | {f"{ns}/hil_check_monitor"}
        up = monitor.spin_until(  # a bound for a node that never comes up, not a wait
            lambda: ours <= monitor.node_names() or not all(procs.running(n) for n in project),
            GRAPH_CEILING_S,
        )
        dead = [n for n in project if not procs.running(n)]
        if dead or not up:
            why = f"{dead[0]} exited with {procs.code(dead[0])}" if dead else "not in the graph"
            return [hc.Finding("start-up", False, f"project nodes did not start: {why}")], facts
        if s.user_cmd:
            procs.start("user", s.user_cmd)

        def judged() -> list[hc.Answer]:
            return monitor.commands if s.replace == "damper_ctrl" else monitor.forces

        def answered() -> int:
            run_id = monitor.readings[-1].run_id if monitor.readings else None
            return len({a.step for a in judged() if a.run_id == run_id})

        def read() -> int:
            return len({r.step for r in monitor.readings})

        # Phase 1: the loop, judged from the moment every loop topic's publisher has matched
        # the monitor (a fast lock-step loop can run hundreds of steps before). Progress is a
        # new step; a stall is none for the lock-step timeout and a margin (rig_sim then ends
        # with its ERROR); the first step may take the start-up time (the user's node loads).
        newest, last_progress = -1, time.monotonic()
        stall_s = (s.lockstep_timeout_s if lockstep else 2.0) + 3.0
        stalled = False
        matched_at = None
        while matched_at is None or max(answered(), read()) < s.steps:  # readings count too:
            rclpy.spin_once(monitor.node, timeout_sec=0.02)  # a silent peer ends it as well
            now = time.monotonic()
            # In real time the rig steps whether or not the user's node is up yet: judge
            # from its first answer (its readiness signal), or from --startup-timeout-s on,
            # when it is judged silent. (A driver that took 5 s to start under load was
            # judged silent on the 450 readings before its first answer.)
            ready = lockstep or any(judged()) or now - started_at > s.startup_timeout_s
            if matched_at is None and monitor.matched() and ready:
                matched_at = now
                monitor.since(now)
            if monitor.readings and monitor.readings[-1].step > newest:  # re-sends are not
                newest, last_progress = monitor.readings[-1].step, now
            limit = stall_s if newest > 0 else s.startup_timeout_s + 3.0
            unmatched = matched_at is None and now - started_at > GRAPH_CEILING_S
            if (
                now - last_progress > limit
                or unmatched
                or (s.replace != "rig_sim" and not procs.running("rig_sim"))
            ):
                stalled = True
                break
            if s.user_cmd and not procs.running("user"):
                findings.append(
                    hc.Finding(
                        "start-up",
                        False,
                        f"the user's command exited with {procs.code('user')} before the loop ran",
                    )
                )
                stalled = True
                break
        if matched_at is None:
            missing = [
                t for t, sub in monitor.subscriptions.items() if not sub.get_publisher_count()
            ]
            findings.append(
                hc.Finding("start-up", False, f"no publisher on {', '.join(missing)} matched")
            )
        monitor.spin_for(0.3)  # answers in flight
        loop_s = time.monotonic() - started_at
        facts.append(("loop", f"{answered()} steps answered in {loop_s:.1f} s (incl. start-up)"))
        if stalled and answered() < s.steps:
            rig_code = None if s.replace == "rig_sim" else procs.code("rig_sim")
            findings.append(
                hc.Finding(
                    "progress",
                    False,
                    f"the loop stopped at "
                    f"{answered()} of {s.steps} steps"
                    + (f"; rig_sim exited with {rig_code}" if rig_code is not None else ""),
                )
            )
        findings += judge_loop(s, monitor, limits, lockstep, stalled, period)  # since the match
        findings.append(hc.check_qos(monitor.endpoints(ours), monitor.qos_events))

        # Phase 2: the fail-safes (only with the user's node under our control).
        if not s.user_cmd:
            findings.append(
                hc.Finding(
                    "fail-safe",
                    None,
                    "no USER_CMD: the stop tests need to start and stop the user's node",
                )
            )
        elif not stalled:
            findings += stop_tests(s, monitor, procs, values, lockstep, ours)
        facts.append(("total", f"{time.monotonic() - started_at:.1f} s"))
        return findings, facts
    finally:
        procs.stop_all()
        monitor.node.destroy_node()
        rclpy.try_shutdown()


def judge_loop(
    s: Settings, m: Monitor, limits: hc.Limits, lockstep: bool, stalled: bool, period: float
) -> list[hc.Finding]:
    """Handshake, latency and values of the substitute's part of the loop."""
    findings: list[hc.Finding] = []
    if s.replace == "rig_sim":
        findings += hc.check_readings(m.readings, limits, lockstep=lockstep, forces=m.forces)
        who, answers = "the loop (damper_ctrl + current_driver)", m.forces
    elif s.replace == "damper_ctrl":
        who, answers = "controller", m.commands
        findings.append(hc.check_commands(m.commands, limits))
    else:
        who, answers = "driver", m.forces
        findings.append(hc.check_forces(m.forces, limits))
    handshake, latency = hc.check_handshake(
        m.readings, answers, who=who, lockstep=lockstep, stalled=stalled
    )
    findings = handshake + findings
    findings.append(
        hc.check_latency(latency, period, lockstep=lockstep, max_late_fraction=s.max_late_fraction)
    )
    return findings


def stop_tests(
    s: Settings, m: Monitor, procs: Processes, values: dict, lockstep: bool, ours: set[str]
) -> list[hc.Finding]:
    """Stop a project node (the user's node must go fail-safe), then kill the user's node
    (the project must go fail-safe); docs/hil.md, "Fail-safe"."""
    out: list[hc.Finding] = []
    max_a = float(values["current_driver"]["max_current_a"])
    wait = s.failsafe_wait_s
    # --- a project node stops: what the user's node must provide
    if s.replace == "current_driver":
        if lockstep:
            out.append(
                hc.Finding(
                    "user fail-safe",
                    None,
                    "lock-step: with the controller "
                    "stopped nothing steps (the rig waits), so the driver's "
                    "watchdog cannot be seen; run --mode realtime",
                )
            )
        else:
            t0 = time.monotonic()
            procs.kill("damper_ctrl")
            m.spin_until(
                lambda: any(
                    f.t_s > t0 and f.watchdog_active and f.extra and max(f.extra) <= 0.02 * max_a
                    for f in m.forces
                ),
                wait,
            )
            after = [f for f in m.forces if f.t_s > t0]
            finding = hc.check_watchdog(
                after, max_a, who="driver", stopped="damper_ctrl", within_s=wait, stop_t_s=t0
            )
            finding.check = "user fail-safe"
            out.append(finding)
    elif s.replace == "rig_sim":
        t0 = time.monotonic()
        k0 = max((r.step for r in m.readings), default=0)
        procs.kill("current_driver")

        def rig_reacted() -> bool:
            error = m.errors_from(t0, exclude=ours)
            if lockstep:
                return bool(error) or not procs.running("user")
            return bool(error) and max(r.step for r in m.readings) > k0 + 20

        ok = m.spin_until(rig_reacted, wait)
        error = m.errors_from(t0, exclude=ours)
        if lockstep:
            detail = (
                f"rig: ERROR '{error[0][4]}'" if error else "rig: no ERROR on /diagnostics"
            ) + (
                f", exited with {procs.code('user')}"
                if not procs.running("user")
                else ", still running"
            )
        else:
            stepped = max(r.step for r in m.readings) - k0
            detail = f"rig stepped {stepped} more steps; " + (
                f"ERROR '{error[0][4]}'" if error else "no ERROR on /diagnostics"
            )
        out.append(
            hc.Finding(
                "user fail-safe",
                ok,
                f"current_driver killed: {detail} "
                f"(wanted within {wait:g} s: "
                + (
                    "an ERROR or a non-zero exit)"
                    if lockstep
                    else "stepping on with the off-state force, and an ERROR)"
                ),
            )
        )
    else:
        out.append(
            hc.Finding(
                "user fail-safe",
                None,
                "a controller only answers readings: nothing to provide when a project node stops",
            )
        )

    # --- the user's node crashes: what the project shows
    t0 = time.monotonic()
    procs.kill("user")
    if s.replace == "rig_sim":
        alive = [n for n in ("damper_ctrl",) if procs.running(n)]
        m.spin_for(2.0)
        newest = max((r.step for r in m.readings), default=-1)
        late = [c for c in m.commands if c.t_s > t0 + 0.5 and c.step > newest]
        ok = bool(alive) and procs.running("damper_ctrl") and not late
        out.append(
            hc.Finding(
                "project fail-safe",
                ok,
                "rig killed: damper_ctrl "
                + (
                    "stays up and sends no command for a step it was not asked"
                    if ok
                    else "ended or sent commands for steps nobody asked"
                ),
            )
        )
        return out
    if lockstep:
        m.spin_until(lambda: not procs.running("rig_sim"), s.lockstep_timeout_s + wait)
        code = procs.code("rig_sim")

        def errors() -> list:
            return [d for d in m.errors_from(t0) if d[2].startswith("rig_sim")]

        m.spin_until(lambda: bool(errors()), 3.0)
        # The exit status is the verdict; its last ERROR goes out on volatile /diagnostics
        # just before it exits and can be lost with the process: shown, not required.
        error = errors()
        shown = (
            f", ERROR '{error[0][4]}'"
            if error
            else ", its final ERROR did not reach the monitor (volatile, sent as it exits)"
        )
        out.append(
            hc.Finding(
                "project fail-safe",
                code == 1,
                f"{s.replace} killed: rig_sim "
                + (f"exited with {code}" if code is not None else "still running")
                + shown
                + f" (wanted: exit 1 after lockstep_timeout_s {s.lockstep_timeout_s:g} s)",
            )
        )
        return out
    if s.replace == "damper_ctrl":
        m.spin_until(
            lambda: any(
                f.t_s > t0 and f.watchdog_active and f.extra and max(f.extra) <= 0.02 * max_a
                for f in m.forces
            ),
            wait,
        )
        finding = hc.check_watchdog(
            [f for f in m.forces if f.t_s > t0],
            max_a,
            who="current_driver",
            stopped="the controller",
            within_s=wait,
            stop_t_s=t0,
        )
        finding.check = "project fail-safe"
        out.append(finding)
        return out

    def fail_safe_shown() -> bool:
        return any(
            d[2].startswith("rig_sim") and d[5].get("fail_safe_active") == "True"
            for d in m.errors_from(t0)
        )

    ok = m.spin_until(fail_safe_shown, wait) and procs.running("rig_sim")
    out.append(
        hc.Finding(
            "project fail-safe",
            ok,
            "driver killed: rig_sim "
            + (
                "reports ERROR fail_safe_active and steps on with the off-state force"
                if ok
                else f"showed no fail-safe within {wait:g} s"
            ),
        )
    )
    return out
