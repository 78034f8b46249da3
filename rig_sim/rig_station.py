"""rig_sim's per-step core: the simulator, the force answers it waits for, the fail-safe.

- lockstep: step k advances only when the force answering step k arrives; that
  force acts during the step from k to k+1 (one control period of transport
  delay, as in a sampled hardware loop).
- realtime: each tick applies the newest valid force (zero-order hold). If none
  has arrived for ``driver_timeout_s`` the rig applies the off-state (0 A) force
  of its own damper model, because the dampers are still physically there, and
  reports ERROR until the driver answers again.
"""

from __future__ import annotations

import math
import time
from collections import deque

import numpy as np

from damper_ctrl.mr_damper import MRDamperBank
from rig_sim.hunting_monitor import HuntingMonitor, HuntingStatus
from rig_sim.input_check import InputCounters, RejectedInput, checked_array
from rig_sim.parameter_spec import CPU_AFFINITY
from rig_sim.resources import config_check
from rig_sim.simulator import RigSimulator, SensorReading


class RigStation:
    """Owns time: advances the simulator on valid force answers (see module docstring)."""

    def __init__(
        self,
        simulator: RigSimulator,
        *,
        lockstep: bool,
        off_state_dampers: MRDamperBank | None = None,
        driver_timeout_s: float = 0.05,
        hunting: HuntingMonitor | None = None,
    ) -> None:
        self.simulator = simulator
        self.lockstep = lockstep
        self.off_state_dampers = off_state_dampers
        self.driver_timeout_s = driver_timeout_s
        self.hunting = hunting
        self.counters = InputCounters()
        self.n_dampers = len(simulator.damper_names)
        self.applied_force_n = np.zeros(self.n_dampers)
        self.fail_safe_active = False
        self.fail_safe_entries = 0
        self._held_force = np.zeros(self.n_dampers)
        self._held_index = -1
        self._last_force_time_s = 0.0
        self.reading: SensorReading = simulator.sensors()

    @property
    def step_index(self) -> int:
        return self.simulator.step_index

    def _checked_force(self, answers_step_index: int, force_n) -> np.ndarray | None:
        k = self.simulator.step_index
        try:
            force = checked_array("force", force_n, self.n_dampers)
            if answers_step_index < (k if self.lockstep else self._held_index + 1):
                raise RejectedInput(
                    "stale", f"force answers step {answers_step_index}, the rig is at step {k}"
                )
            if answers_step_index > k:
                raise RejectedInput(
                    "future",
                    f"force answers step {answers_step_index}, the rig is only at step {k}",
                )
        except RejectedInput as error:
            self.counters.reject(error)
            return None
        self.counters.accepted += 1
        return force

    def on_force(self, answers_step_index: int, force_n, now_s: float = 0.0) -> bool:
        """Take a force answer. In lockstep a valid answer advances one step (returns True)."""
        force = self._checked_force(answers_step_index, force_n)
        if force is None:
            return False
        if self.lockstep:
            self._advance(force)
            return True
        self._held_force, self._held_index = force, answers_step_index
        self._last_force_time_s = now_s
        if self.fail_safe_active:
            self.fail_safe_active = False
        return False

    def tick(self, now_s: float) -> None:
        """realtime: advance one step with the held force, or the off-state force if the
        driver has been silent for longer than ``driver_timeout_s`` (``now_s`` wall clock)."""
        if now_s - self._last_force_time_s > self.driver_timeout_s and self.off_state_dampers:
            if not self.fail_safe_active:
                self.fail_safe_active = True
                self.fail_safe_entries += 1
                self.off_state_dampers.reset()
            reading = self.reading
            force = self.off_state_dampers.step(
                reading.damper_stroke, reading.damper_stroke_rate, np.zeros(self.n_dampers)
            )
        else:
            force = self._held_force
        self._advance(force)

    def start_clock(self, now_s: float) -> None:
        """realtime: the driver's silence is measured from here."""
        self._last_force_time_s = now_s

    def _advance(self, force: np.ndarray) -> None:
        self.simulator.step(force)
        self.applied_force_n = force
        self.reading = self.simulator.sensors()
        if self.hunting is not None:
            self.hunting.add(self.reading.bogie_frame_lateral_accel)

    def hunting_status(self) -> HuntingStatus | None:
        return None if self.hunting is None else self.hunting.check(self.simulator.speed_mps)


class RealtimeSchedule:
    """Absolute-deadline pacing of realtime steps, and an honest count of the misses.

    Step slot j (j = 1, 2, ...; slot 0 publishes the initial reading at ``start_s``) is
    due at ``start_s + j·T`` and must be done (stepped and published) by
    ``start_s + (j+1)·T``; a step that finishes later is a deadline miss. A late step
    does not move the schedule: the following steps run back to back until they are on
    time again (catch-up), so simulated time stays locked to the wall clock. When more
    than ``max_catch_up`` whole periods are already overdue, the schedule skips them
    instead: each skipped period counts as a miss and as ``skipped``, and from then on
    simulated time trails the wall clock by the skipped periods.

    Period error, as before: |interval between consecutive step starts - T|; lateness:
    step start - its due time; duration: step start to published. All kept for the last
    ``keep`` steps.
    """

    def __init__(
        self, period_s: float, start_s: float, max_catch_up: int = 10, keep: int = 600_000
    ) -> None:
        self.period_s = period_s
        self.start_s = start_s
        self.max_catch_up = max_catch_up
        self.slot = 1
        self.steps = 0
        self.misses = 0
        self.skipped = 0
        self.worst_lateness_s = 0.0
        self.starts: deque[float] = deque(maxlen=keep)
        self.lateness: deque[float] = deque(maxlen=keep)
        self.durations: deque[float] = deque(maxlen=keep)

    def next_start_s(self) -> float:
        return self.start_s + self.slot * self.period_s

    def sleep_until_due(self) -> None:
        """Sleep (monotonic clock) until the current slot is due; at once if it already is."""
        delay = self.next_start_s() - time.monotonic()
        if delay > 0.0:
            time.sleep(delay)

    def record(self, started_s: float, finished_s: float) -> None:
        """The step of the current slot ran from ``started_s`` to ``finished_s``."""
        due = self.start_s + self.slot * self.period_s
        if finished_s > due + self.period_s:
            self.misses += 1
        lateness = started_s - due
        self.worst_lateness_s = max(self.worst_lateness_s, lateness)
        self.starts.append(started_s)
        self.lateness.append(lateness)
        self.durations.append(finished_s - started_s)
        self.steps += 1
        self.slot += 1
        # Slots whose due time has passed by whole periods (the current one excluded).
        overdue = math.floor((finished_s - self.start_s) / self.period_s) - self.slot
        if overdue > self.max_catch_up:
            self.slot += overdue
            self.misses += overdue
            self.skipped += overdue

    def summary(self, rate_hz: float) -> str:
        """One line: misses, skipped periods, period error and lateness percentiles."""
        starts = np.asarray(self.starts)
        errors_ms = np.abs(np.diff(starts) - self.period_s) * 1e3
        late_ms = np.asarray(self.lateness) * 1e3
        p50, p99, worst = np.percentile(errors_ms, [50, 99, 100]) if errors_ms.size else (0, 0, 0)
        l99, lmax = np.percentile(late_ms, [99, 100]) if late_ms.size else (0, 0)
        took_ms = np.asarray(self.durations) * 1e3
        d50, d99 = np.percentile(took_ms, [50, 99]) if took_ms.size else (0, 0)
        return (
            f"realtime: {self.steps} steps at {rate_hz:.0f} Hz, deadline misses "
            f"{self.misses} ({100 * self.misses / max(self.steps + self.skipped, 1):.3f} %), "
            "skipped periods "
            f"{self.skipped}, period error p50 {p50:.3f} ms p99 {p99:.3f} ms max {worst:.3f} ms"
            f", lateness p99 {l99:.3f} ms max {lmax:.3f} ms, step+publish p50 {d50:.3f} ms "
            f"p99 {d99:.3f} ms"
        )


# ---------------------------------------------------------------- parameters and builder


def excitation_from_text(text: str):
    """An excitation from a parameter string: ``none``, a name in config/excitation/, a YAML
    file, or an inline YAML mapping such as ``{type: sinusoidal, lateral_amplitude_m: 0.003,
    wavelength_m: 20}``. Raises ValueError with the reason."""
    import yaml

    from rig_sim.config_errors import load_yaml
    from rig_sim.excitation import make_excitation
    from rig_sim.resources import resolve_config

    text = text.strip()
    if text in ("", "none"):
        return make_excitation({"type": "none"})
    if text.startswith("{"):
        try:
            spec = yaml.safe_load(text)
        except yaml.YAMLError as error:
            raise ValueError(f"excitation={text!r} is not a YAML mapping: {error}") from None
    else:
        try:
            path = resolve_config("excitation", text)
        except FileNotFoundError as error:
            raise ValueError(f"excitation={text!r}: {error}") from None
        spec = load_yaml(path, "excitation")
    try:
        return make_excitation(spec)
    except (ValueError, TypeError, FileNotFoundError) as error:
        raise ValueError(f"excitation={text!r}: {error}") from None


def _check_excitation(text: str) -> None:
    excitation_from_text(text)


def _spec(*args, **kwargs):
    from rig_sim.parameter_spec import ParamSpec

    return ParamSpec(*args, **kwargs)


PARAMETERS = (
    _spec(
        "vehicle",
        "high_speed_train",
        "vehicle on the rollers: a name in config/vehicles/ or a YAML file",
        check=config_check("vehicles"),
    ),
    _spec(
        "speed_kmh",
        200.0,
        "roller surface speed, i.e. running speed [km/h]; may change while running",
        minimum=1.0,
        maximum=600.0,
        read_only=False,
    ),
    _spec(
        "mode",
        "lockstep",
        "lockstep: step k advances when the force answering step k "
        "arrives (deterministic); realtime: paced by the wall clock, zero-order hold",
        choices=("lockstep", "realtime"),
    ),
    _spec(
        "control_period_s",
        0.001,
        "control exchange period [s]; /clock advances by this every step",
        minimum=1e-4,
        maximum=0.1,
    ),
    _spec(
        "physics_substeps",
        4,
        "physics integration sub-steps per control period",
        minimum=1,
        maximum=1000,
    ),
    _spec(
        "excitation",
        "none",
        "roller excitation: none, a name in config/excitation/, a "
        "YAML file, or an inline YAML mapping",
        check=_check_excitation,
    ),
    _spec(
        "nonlinear_contact",
        True,
        "creep saturation and flange contact (false: linear "
        "contact, for comparison with the eigenvalue analysis)",
    ),
    _spec(
        "initial_wheelset_lateral_m",
        0.0,
        "initial lateral displacement of every wheelset [m], the disturbance of a stability run",
        minimum=-0.02,
        maximum=0.02,
    ),
    _spec(
        "damper",
        "railway_secondary_lateral",
        "MR damper model (config/dampers/) the rig "
        "uses for the off-state force when the driver is silent",
        check=config_check("dampers"),
    ),
    _spec(
        "driver_timeout_s",
        0.05,
        "realtime: driver silence [s] after which the rig applies "
        "the off-state damper force and reports ERROR",
        minimum=0.001,
        maximum=60.0,
    ),
    _spec(
        "lockstep_timeout_s",
        5.0,
        "lockstep: wall-clock wait [s] for a step's force before an ERROR and a non-zero exit",
        minimum=0.05,
        maximum=3600.0,
    ),
    _spec(
        "startup_timeout_s",
        60.0,
        "wall-clock wait [s] for damper_ctrl and current_driver to appear before the first step",
        minimum=0.1,
        maximum=3600.0,
    ),
    _spec(
        "realtime_factor",
        1.0,
        "realtime: simulated seconds per wall second",
        minimum=0.01,
        maximum=100.0,
    ),
    _spec(
        "realtime_max_catch_up",
        10,
        "realtime: overdue periods the stepping thread catches up on back to back; beyond "
        "that it skips them (each skipped period counts as a deadline miss)",
        minimum=0,
        maximum=100000,
    ),
    _spec(
        "realtime_priority",
        0,
        "realtime: SCHED_FIFO priority of rig_sim's threads (stepping thread +1), as "
        "ros2_control does, for a machine with a core to spare; 0 (default): normal "
        "scheduling (on 2 cores, priority 50 starved the driver: its 20 ms watchdog took "
        "300 ms to trip); without the privilege rig_sim warns and runs normally",
        minimum=0,
        maximum=98,
    ),
    _spec(
        "max_steps", 0, "stop after this many steps and exit 0 (0: run until stopped)", minimum=0
    ),
    _spec(
        "state_publish_every",
        1,
        "publish /rig/state every N steps (0: never); skipped while nobody subscribes",
        minimum=0,
    ),
    _spec(
        "clock_publish_every",
        1,
        "publish /clock (k·control_period_s) every N steps; between them the peers' sim "
        "time holds the last value",
        minimum=1,
    ),
    _spec(
        "sensors_subscribers",
        2,
        "lockstep: start once this many subscribers of "
        "/rig/sensors are matched (damper_ctrl and current_driver, plus any recorder)",
        minimum=0,
        maximum=100,
    ),
    _spec(
        "state_subscribers",
        0,
        "lockstep: also wait for this many subscribers of "
        "/rig/state (a recorder that must see step 0)",
        minimum=0,
        maximum=100,
    ),
    _spec(
        "diagnostics_period_s",
        1.0,
        "wall-clock period of /diagnostics [s]",
        minimum=0.05,
        maximum=60.0,
    ),
    CPU_AFFINITY,
    _spec(
        "contract_version",
        1,  # rig_sim/contract.py: CONTRACT_VERSION (test_hil_contract.py ties the two)
        "version of the HIL contract (docs/hil.md) this rig_sim speaks; read-only, a "
        "substitute reads it and refuses a version it does not know",
        minimum=1,
        maximum=1,
    ),
)


def build_rig_station(values: dict) -> RigStation:
    """The rig's core from validated parameter values (node and direct mode alike)."""
    from damper_ctrl.mr_damper import load_damper
    from rig_sim.parameter_spec import resolve
    from rig_sim.vehicle import load_vehicle

    values = resolve(PARAMETERS, values)
    vehicle = load_vehicle(values["vehicle"])
    simulator = RigSimulator(
        vehicle,
        speed_mps=values["speed_kmh"] / 3.6,
        excitation=excitation_from_text(values["excitation"]),
        control_period_s=values["control_period_s"],
        physics_substeps=values["physics_substeps"],
        nonlinear_contact=values["nonlinear_contact"],
        mr_dampers=True,
    )
    if values["initial_wheelset_lateral_m"]:
        simulator.perturb(values["initial_wheelset_lateral_m"])
    n_dampers = len(simulator.damper_names)
    off_state = None
    if n_dampers:
        off_state = MRDamperBank(
            load_damper(values["damper"]), n_dampers, values["control_period_s"]
        )
    reading = simulator.sensors()
    hunting = HuntingMonitor(
        reading.bogie_frame_accel_locations,
        1.0 / values["control_period_s"],
        bogie_mass_kg(vehicle),
    )
    return RigStation(
        simulator,
        lockstep=values["mode"] == "lockstep",
        off_state_dampers=off_state,
        driver_timeout_s=values["driver_timeout_s"],
        hunting=hunting,
    )


def bogie_mass_kg(vehicle) -> float:
    """Bogie mass for the EN 14363 limit (REFERENCE.md §3): frame plus its wheelsets.

    Vehicles without bogies (a single wheelset) use the wheelset mass."""
    topology = vehicle.topology
    wheelset = vehicle.get("wheelset.mass_kg")
    if not topology.get("bogies"):
        return wheelset
    return vehicle.get("bogie.mass_kg") + topology["wheelsets_per_bogie"] * wheelset
