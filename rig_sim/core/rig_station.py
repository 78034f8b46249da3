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

import array
import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from rig_common.config_errors import load_yaml
from rig_common.input_check import InputCounters, RejectedInput, checked_array
from rig_common.parameter_spec import CPU_AFFINITY, ParamSpec, resolve
from rig_common.resources import config_check, resolve_config
from rig_common.run_identity import new_run_id
from rig_sim.core.excitation import make_excitation
from rig_sim.core.hunting_monitor import HuntingMonitor
from rig_sim.core.simulator import RigSimulator, SensorReading
from rig_sim.core.vehicle import Vehicle, load_vehicle


class OffStateDampers(Protocol):
    """The rig's own model of its dampers at 0 A, applied while the driver is silent.

    rig_sim does not know the damper law: the loop composition hands it one
    (rig_loop.composition, an MR damper bank of damper_ctrl.core.mr_damper)."""

    def reset(self) -> None: ...

    def step(
        self, stroke_m: np.ndarray, stroke_rate_m_s: np.ndarray, coil_current_a: np.ndarray
    ) -> np.ndarray: ...


# (damper name or path, number of dampers, control period in s) -> the off-state dampers
OffStateFactory = Callable[[str, int, float], OffStateDampers]


@dataclass(frozen=True)
class Divergence:
    """Why rig_sim stopped stepping, and the last finite state it had."""

    reason: str
    last_finite_step: int
    last_finite_position: np.ndarray


class RigStation:
    """Owns time: advances the simulator on valid force answers (see module docstring).

    Forces are taken only when they name this run (``run_id``), a step the rig can use,
    finite values within ``max_force_n``. A non-finite state, or one beyond
    ``max_displacement`` / ``max_acceleration_mps2``, stops the stepping for good
    (:attr:`divergence`): the caller reports it and ends (lockstep) or holds (realtime).
    """

    def __init__(
        self,
        simulator: RigSimulator,
        *,
        lockstep: bool,
        off_state_dampers: OffStateDampers | None = None,
        driver_timeout_s: float = 0.05,
        hunting: HuntingMonitor | None = None,
        run_id: int = 1,
        max_force_n: float = float("inf"),
        max_displacement: float = float("inf"),
        max_acceleration_mps2: float = float("inf"),
    ) -> None:
        self.simulator = simulator
        self.lockstep = lockstep
        self.off_state_dampers = off_state_dampers
        self.driver_timeout_s = driver_timeout_s
        self.hunting = hunting
        self.run_id = run_id
        self.max_force_n = max_force_n
        self.max_displacement = max_displacement
        self.max_acceleration_mps2 = max_acceleration_mps2
        self.counters = InputCounters()
        self.counters.rejected["out_of_range"] = 0  # on /diagnostics from the start
        self.n_dampers = len(simulator.damper_names)
        self.n_dofs = len(simulator.dof_names)
        self.applied_force_n = np.zeros(self.n_dampers)
        self.fail_safe_active = False
        self.fail_safe_entries = 0
        self.driver_watchdog_active = False  # the last accepted force said commands stopped
        self.divergence: Divergence | None = None
        self._held_force = np.zeros(self.n_dampers)
        self._held_index = -1
        self._last_force_time_s = 0.0
        self._answered = False  # realtime: a first force was taken (silences count after it)
        self.longest_driver_silence_s = 0.0  # realtime: longest gap between taken forces
        self.longest_answer_lag_steps = 0  # realtime: rig step - answered step, largest taken
        self.reading: SensorReading = simulator.sensors()
        self._last_finite_position = self._positions()

    @property
    def step_index(self) -> int:
        return self.simulator.step_index

    def _positions(self) -> np.ndarray:
        return self.simulator.state_vector[: self.n_dofs]

    def _checked_force(self, run_id: int, answers_step_index: int, force_n) -> np.ndarray | None:
        """The force if it can be used, else None (counted by reason). The run first: a
        flood of foreign messages costs an integer compare each."""
        try:
            if run_id != self.run_id:
                raise RejectedInput(
                    "foreign_run", f"force names run {run_id}, this rig runs {self.run_id}"
                )
            force = checked_array("force", force_n, self.n_dampers)
            largest = float(np.abs(force).max()) if self.n_dampers else 0.0
            if largest > self.max_force_n:
                raise RejectedInput(
                    "out_of_range",
                    f"force {largest:.6g} N exceeds max_damper_force_n {self.max_force_n:g} N",
                )
            k = self.simulator.step_index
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

    def reject_foreign_run(self, run_id: int | None) -> None:
        """Count a force that names another run (None: not a loop message at all)."""
        named = "no run" if run_id is None else f"run {run_id}"
        self.counters.reject(
            RejectedInput("foreign_run", f"force names {named}, this rig runs {self.run_id}")
        )

    def on_force(
        self,
        answers_step_index: int,
        force_n,
        now_s: float = 0.0,
        *,
        run_id: int | None = None,
        watchdog_active: bool = False,
    ) -> bool:
        """Take a force answer (``run_id`` None: this run's, e.g. direct mode). In lockstep
        a valid answer advances one step (returns True)."""
        if self.divergence is not None:
            return False
        run = self.run_id if run_id is None else run_id
        force = self._checked_force(run, answers_step_index, force_n)
        if force is None:
            return False
        self.driver_watchdog_active = watchdog_active
        if self.lockstep:
            self._advance(force)
            return True
        self._held_force, self._held_index = force, answers_step_index
        if self._answered:  # where a fail-safe entry comes from: late answers or none
            silence = now_s - self._last_force_time_s
            self.longest_driver_silence_s = max(self.longest_driver_silence_s, silence)
        lag = self.simulator.step_index - answers_step_index
        self.longest_answer_lag_steps = max(self.longest_answer_lag_steps, lag)
        self._answered = True
        self._last_force_time_s = now_s
        if self.fail_safe_active:
            self.fail_safe_active = False
        return False

    def tick(self, now_s: float) -> None:
        """realtime: advance one step with the held force, or the off-state force if the
        driver has been silent for longer than ``driver_timeout_s`` (``now_s`` wall clock).
        After a divergence it does nothing: the rig holds its last finite state."""
        if self.divergence is not None:
            return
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
        try:
            self.simulator.step(force)
        except FloatingPointError as error:
            self._diverged(str(error))
            return
        reading = self.simulator.sensors()
        why = self._beyond_bounds(reading)
        if why:
            self._diverged(why)
            return
        self.applied_force_n = force
        self.reading = reading
        if self.hunting is not None:
            self.hunting.add(reading.bogie_frame_lateral_accel)

    def _beyond_bounds(self, reading: SensorReading) -> str:
        """'' if the new state is finite and within the bounds, else what is not."""
        position = self._positions()
        largest = float(np.abs(position).max()) if position.size else 0.0
        if not math.isfinite(largest) or largest > self.max_displacement:
            dof = self.simulator.dof_names[int(np.argmax(np.abs(position)))]
            return (
                f"{dof} = {position[int(np.argmax(np.abs(position)))]:.6g} beyond "
                f"max_displacement {self.max_displacement:g} at step {self.simulator.step_index}"
            )
        accel = np.concatenate((reading.bogie_frame_lateral_accel, reading.carbody_lateral_accel))
        worst = float(np.abs(accel).max()) if accel.size else 0.0
        if not math.isfinite(worst) or worst > self.max_acceleration_mps2:
            return (
                f"measured acceleration {worst:.6g} m/s^2 beyond max_acceleration_mps2 "
                f"{self.max_acceleration_mps2:g} at step {self.simulator.step_index}"
            )
        self._last_finite_position = position
        return ""

    def _diverged(self, why: str) -> None:
        self.divergence = Divergence(
            f"simulation diverged: {why}; stepping stopped",
            self.reading.step_index,
            self._last_finite_position,
        )


@dataclass(frozen=True)
class SteppingPlacement:
    """Where and how rig_sim's realtime stepping runs (:func:`stepping_placement`)."""

    fifo: bool  # ask for SCHED_FIFO at realtime_priority
    confine_to: str  # CPU list (taskset syntax) to pin the process to first; "": leave it
    note: str  # why, for the log and /diagnostics ("" when it is just what was asked)


def stepping_placement(
    priority: int, cpu_affinity: str, usable_cpus: Sequence[int], nodes_in_process: int
) -> SteppingPlacement:
    """SCHED_FIFO for the stepping thread only where it cannot starve the peers (issue 18,
    item 3). Unpinned, a FIFO rig_sim can take every CPU: on 2 cores the driver's 20 ms
    watchdog once took 300 ms to trip. So a FIFO rig_sim without ``cpu_affinity`` first
    confines its process to one CPU, the last it may use, and leaves the others to the
    peers; with a single CPU, or sharing its process with other nodes (rig_bringup's
    default: FIFO would then cover their threads too), it keeps normal scheduling.
    An explicit ``cpu_affinity`` is the user's placement and is kept as it is."""
    if priority <= 0:
        return SteppingPlacement(False, "", "normal (realtime_priority 0)")
    if cpu_affinity:
        return SteppingPlacement(True, "", "")
    if nodes_in_process > 1:
        return SteppingPlacement(
            False,
            "",
            f"normal: rig_sim shares its process with {nodes_in_process - 1} other node(s); "
            "set cpu_affinity to use SCHED_FIFO there",
        )
    if len(usable_cpus) < 2:
        return SteppingPlacement(False, "", "normal: SCHED_FIFO needs a CPU left for the peers")
    cpu = str(max(usable_cpus))
    return SteppingPlacement(True, cpu, f"confined to CPU {cpu}, the others left to the peers")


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

    Period error: |interval between consecutive step starts - T|; lateness: step start -
    its due time; duration: step start to published. Counts and maxima cover the whole
    run; the p50/p99 percentiles cover the last ``window`` steps (default 120 000: two
    minutes at 1 kHz, longer than bench/bench_ros.py's runs). They are kept in three
    float64 ring buffers (array.array) allocated up front, 3 × 8 B × ``window`` = 2.9 MB,
    so memory does not grow with the run (issue 15: 600 000-entry deques of Python floats
    grew rig_sim's RSS by ~61 MB over its first ten minutes). Not a streaming quantile
    sketch: on this machine hdrhistogram's record_value took 35 µs and ddsketch's add
    4.5 µs per value, with three values per 1 ms step; a ring slot costs well under 0.1 µs.
    """

    def __init__(
        self, period_s: float, start_s: float, max_catch_up: int = 10, window: int = 120_000
    ) -> None:
        self.period_s = period_s
        self.start_s = start_s
        self.max_catch_up = max_catch_up
        self.slot = 1
        self.steps = 0
        self.misses = 0
        self.skipped = 0
        self.worst_lateness_s = 0.0
        self.worst_period_error_s = 0.0
        self.worst_duration_s = 0.0
        self.window = window
        # array.array: its item assignment costs a third of a numpy array's; zero-filled
        # now, so the whole window is resident from the start and RSS stays flat
        self._period_errors = array.array("d", bytes(8 * window))
        self._lateness = array.array("d", bytes(8 * window))
        self._durations = array.array("d", bytes(8 * window))
        self._intervals = 0  # period errors recorded (one fewer than steps)
        self._last_start_s: float | None = None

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
        duration = finished_s - started_s
        if lateness > self.worst_lateness_s:  # (comparisons: cheaper than max() per step)
            self.worst_lateness_s = lateness
        if duration > self.worst_duration_s:
            self.worst_duration_s = duration
        if self._last_start_s is not None:
            error = abs(started_s - self._last_start_s - self.period_s)
            if error > self.worst_period_error_s:
                self.worst_period_error_s = error
            self._period_errors[self._intervals % self.window] = error
            self._intervals += 1
        self._last_start_s = started_s
        slot = self.steps % self.window
        self._lateness[slot] = lateness
        self._durations[slot] = duration
        self.steps += 1
        self.slot += 1
        # Slots whose due time has passed by whole periods (the current one excluded).
        overdue = math.floor((finished_s - self.start_s) / self.period_s) - self.slot
        if overdue > self.max_catch_up:
            self.slot += overdue
            self.misses += overdue
            self.skipped += overdue

    def summary(self, rate_hz: float) -> str:
        """One line: misses, skipped periods, period error, lateness and step+publish time
        (percentiles over the last ``window`` steps, maxima over the whole run)."""

        def kept_ms(ring: array.array, count: int) -> np.ndarray:
            return np.frombuffer(ring, dtype=float)[: min(count, self.window)] * 1e3

        errors_ms = kept_ms(self._period_errors, self._intervals)
        late_ms = kept_ms(self._lateness, self.steps)
        took_ms = kept_ms(self._durations, self.steps)
        p50, p99 = np.percentile(errors_ms, [50, 99]) if errors_ms.size else (0, 0)
        l99 = np.percentile(late_ms, 99) if late_ms.size else 0
        d50, d99 = np.percentile(took_ms, [50, 99]) if took_ms.size else (0, 0)
        worst, lmax = self.worst_period_error_s * 1e3, self.worst_lateness_s * 1e3
        return (
            f"realtime: {self.steps} steps at {rate_hz:.0f} Hz, deadline misses "
            f"{self.misses} ({100 * self.misses / max(self.steps + self.skipped, 1):.3f} %), "
            "skipped periods "
            f"{self.skipped}, period error p50 {p50:.3f} ms p99 {p99:.3f} ms max {worst:.3f} ms"
            f", lateness p99 {l99:.3f} ms max {lmax:.3f} ms, step+publish p50 {d50:.3f} ms "
            f"p99 {d99:.3f} ms max {self.worst_duration_s * 1e3:.3f} ms "
            f"(percentiles: last {min(self.steps, self.window)} steps)"
        )


# ---------------------------------------------------------------- parameters and builder


def excitation_from_text(text: str):
    """An excitation from a parameter string: ``none``, a name in config/excitation/, a YAML
    file, or an inline YAML mapping such as ``{type: sinusoidal, lateral_amplitude_m: 0.003,
    wavelength_m: 20}``. Raises ValueError with the reason.

    The same text (and, for a file, the same file contents) gives the same object:
    excitations are immutable (``at_distance`` is a pure function), and a random track's
    synthesis took a third of building a study's run."""
    text = text.strip()
    if text in ("", "none"):
        return make_excitation({"type": "none"})
    if text.startswith("{"):
        return _excitation_of(text, None)
    try:
        path = resolve_config("excitation", text)
    except FileNotFoundError as error:
        raise ValueError(f"excitation={text!r}: {error}") from None
    stat = Path(path).stat()
    return _excitation_of(text, (str(path), stat.st_mtime_ns, stat.st_size))


@functools.lru_cache(maxsize=32)
def _excitation_of(text: str, file: tuple[str, int, int] | None):
    import yaml

    if file is None:
        try:
            spec = yaml.safe_load(text)
        except yaml.YAMLError as error:
            raise ValueError(f"excitation={text!r} is not a YAML mapping: {error}") from None
    else:
        spec = load_yaml(file[0], "excitation")
    try:
        return make_excitation(spec)
    except (ValueError, TypeError, FileNotFoundError) as error:
        raise ValueError(f"excitation={text!r}: {error}") from None


@functools.lru_cache(maxsize=64)
def _check_excitation(text: str) -> None:
    """Raise ValueError unless ``text`` builds an excitation. A text that built once is
    not built again (a random track takes ~50 ms): a study building many runs of one
    excitation paid for it twice per run. (A file edited after that is read at build.)"""
    excitation_from_text(text)


def _spec(*args, **kwargs):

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
        "startup_sinusoid",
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
        50,
        "realtime: SCHED_FIFO priority of rig_sim's threads (stepping thread +1), as "
        "ros2_control's default; without cpu_affinity rig_sim first confines itself to one "
        "CPU so the peers keep the others (stepping_placement); 0: normal scheduling; "
        "without the privilege rig_sim warns and runs normally",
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
    _spec(
        "run_id",
        0,
        "identity of this run, stamped on every reading and echoed by every answer; 0 "
        "(default): a random non-zero id picked at start (docs/hil.md, Run identity)",
        minimum=0,
        maximum=2**63 - 1,
    ),
    _spec(
        "paired_driver",
        "",
        "fully qualified node name of the driver whose damper forces this rig takes (e.g. "
        "/rig/current_driver); '' (default): the sole /rig/damper_force publisher at start. "
        "Any other publisher is reported as ERROR with its GID; in lockstep a second one "
        "at start refuses the run",
    ),
    _spec(
        "max_damper_force_n",
        100_000.0,
        "largest damper force magnitude taken from the wire [N]; beyond it the message is "
        "rejected (out_of_range). Assumed: 3x the default set's largest force (60 kN s/m at "
        "0.5 m/s), far below anything a broken peer's 1e30 could pass for",
        minimum=1.0,
        maximum=1e9,
    ),
    _spec(
        "max_displacement",
        0.5,
        "divergence bound on every generalised coordinate [m or rad]: beyond it (or at a "
        "non-finite state) rig_sim stops stepping and reports ERROR (flange contact keeps a "
        "sound wheelset within about 0.01 m)",
        minimum=1e-3,
        maximum=100.0,
    ),
    _spec(
        "max_acceleration_mps2",
        2000.0,
        "divergence bound on every measured acceleration [m/s^2] (about 200 g; hunting with "
        "flange impacts stays below 100 m/s^2)",
        minimum=1.0,
        maximum=1e7,
    ),
    _spec(
        "recorders",
        0,
        "lockstep: recorders in the handshake (rigctl record --lockstep): rig_sim waits for "
        "this many /rig/recorder_progress publishers and holds a step until every recorder "
        "has acknowledged the one recorder_max_lag_steps before it (docs/recording.md)",
        minimum=0,
        maximum=16,
    ),
    _spec(
        "recorder_max_lag_steps",
        5,
        "lockstep: how many steps a recorder may trail; below the loop topics' queue depth "
        "(10), so a reliable recorder cannot lose a step",
        minimum=1,
        maximum=8,
    ),
    CPU_AFFINITY,
    _spec(
        "contract_version",
        1,  # rig_common/contract.py: CONTRACT_VERSION (test_hil_contract.py ties the two)
        "version of the HIL contract (docs/hil.md) this rig_sim speaks; read-only, a "
        "substitute reads it and refuses a version it does not know",
        minimum=1,
        maximum=1,
    ),
)


def build_rig_station(
    values: dict,
    make_off_state_dampers: OffStateFactory | None = None,
    vehicle: Vehicle | None = None,
) -> RigStation:
    """The rig's core from validated parameter values (node and direct mode alike).

    ``make_off_state_dampers`` builds the fail-safe force law from the ``damper``
    parameter; without it the rig applies no force while its driver is silent.
    ``vehicle``: a validated vehicle to run instead of loading the ``vehicle`` parameter
    (in-process studies that sample its parameters; Vehicle.with_overrides)."""
    values = resolve(PARAMETERS, values)
    vehicle = vehicle if vehicle is not None else load_vehicle(values["vehicle"])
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
    if n_dampers and make_off_state_dampers is not None:
        off_state = make_off_state_dampers(values["damper"], n_dampers, values["control_period_s"])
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
        run_id=values["run_id"] or new_run_id(),
        max_force_n=values["max_damper_force_n"],
        max_displacement=values["max_displacement"],
        max_acceleration_mps2=values["max_acceleration_mps2"],
    )


def bogie_mass_kg(vehicle) -> float:
    """Bogie mass for the EN 14363 limit (REFERENCE.md §3): frame plus its wheelsets.

    Vehicles without bogies (a single wheelset) use the wheelset mass."""
    topology = vehicle.topology
    wheelset = vehicle.get("wheelset.mass_kg")
    if not topology.get("bogies"):
        return wheelset
    return vehicle.get("bogie.mass_kg") + topology["wheelsets_per_bogie"] * wheelset
