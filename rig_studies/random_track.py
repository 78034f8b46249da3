"""Critical speed on a random irregular track by the jump in wheelset displacement.

Seed 000 §6.5 finds its 275 / 319 / 328 km/h by running the vehicle on a random irregular
track and reading where the wheelset displacement jumps from a low to a high level. The
statistic and the jump criterion are in docs/critical_speed_methods.md §3 (with the record
of their one revision): RMS of the worst wheelset's lateral displacement relative to the
track over the tail; unstable from the level half-way between the lowest and the highest
grid speed's values; per seed the critical speed is the lowest unstable grid speed; the
report gives median and range over the seeds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rig_loop.direct import DirectLoop
from rig_loop.ensemble import run_direct_many
from rig_sim.core.vehicle import load_vehicle
from rig_studies.bifurcation import MODES, mode_run
from rig_studies.executors import execute_batched
from rig_studies.scenario import excitation_with_seed

JUMP_MIN_RATIO = 2.0  # a jump at least doubles the statistic (criterion v2, docs §3)


@dataclass(frozen=True)
class RandomTrackSettings:
    """The random-track sweep of one vehicle (docs/critical_speed_methods.md §3)."""

    vehicle: str
    speeds_kmh: tuple[float, ...] = tuple(float(v) for v in range(180, 361, 10))
    seeds: tuple[int, ...] = (1, 2, 3)
    duration_s: float = 6.0
    tail_s: float = 2.0
    excitation: str = "random_german_low"
    modes: tuple[str, ...] = ("passive_off", "passive_on", "semi_active")
    parameter_file: str | None = None
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)

    @classmethod
    def from_mapping(
        cls,
        data: Mapping[str, Any],
        vehicle: str,
        *,
        parameter_file: str | None = None,
        overrides: Mapping[str, Mapping[str, Any]] | None = None,
    ) -> RandomTrackSettings:
        known = {"vehicle", "speeds_kmh", "seeds", "duration_s", "tail_s", "excitation", "modes"}
        bad = sorted(set(data) - known)
        if bad:
            raise ValueError(
                f"random_track: unknown key(s) {', '.join(bad)}; known: {', '.join(sorted(known))}"
            )
        kw: dict[str, Any] = {"vehicle": str(data.get("vehicle", vehicle))}
        if "speeds_kmh" in data:
            kw["speeds_kmh"] = tuple(sorted(float(v) for v in data["speeds_kmh"]))
        if "seeds" in data:
            kw["seeds"] = tuple(int(s) for s in data["seeds"])
        for key in ("duration_s", "tail_s"):
            if key in data:
                kw[key] = float(data[key])
        if "excitation" in data:
            kw["excitation"] = str(data["excitation"])
        if "modes" in data:
            unknown = [m for m in data["modes"] if m not in MODES]
            if unknown:
                raise ValueError(f"random_track.modes: unknown {unknown}; known {list(MODES)}")
            kw["modes"] = tuple(data["modes"])
        settings = cls(
            **kw,
            parameter_file=parameter_file,
            overrides={k: dict(v) for k, v in (overrides or {}).items()},
        )
        settings.check()
        return settings

    def check(self) -> None:
        """The method's own rules: a grid of at most 10 km/h and at least 3 seeds."""
        steps = np.diff(self.speeds_kmh)
        if len(self.speeds_kmh) < 2 or np.any(steps > 10.0 + 1e-9) or np.any(steps <= 0):
            raise ValueError(
                f"random_track.speeds_kmh must be an ascending grid with steps <= 10 km/h, "
                f"got {list(self.speeds_kmh)}"
            )
        if len(set(self.seeds)) < 3:
            raise ValueError(f"random_track.seeds needs >= 3 distinct seeds, got {self.seeds}")
        if not 0 < self.tail_s < self.duration_s:
            raise ValueError(
                f"random_track: need 0 < tail_s < duration_s, got {self.tail_s}, {self.duration_s}"
            )


@dataclass(frozen=True)
class TrackPoint:
    mode: str
    speed_kmh: float
    seed: int
    wheelset_rms_m: float  # the statistic s(v) of the worst wheelset


@dataclass(frozen=True)
class SeedCriticalSpeed:
    """The jump of one seed: ``bound`` '>' (kmh None) or '<=' when the grid holds no jump."""

    seed: int
    kmh: float | None
    bound: str  # "" | ">" | "<="
    non_monotone: bool


def jump_critical_speed(
    speeds_kmh: Sequence[float], rms_m: Sequence[float], flange_clearance_m: float
) -> tuple[float | None, str, bool]:
    """(critical km/h or None, bound, non-monotone) of one seed's sweep.

    Criterion v2 (docs/critical_speed_methods.md §3): unstable where the statistic reaches
    the level half-way between its values at the lowest and the highest grid speed; the
    critical speed is the lowest such speed. When the two ends differ by less than the 2x
    a jump needs, the whole grid is on one side of it: '<=' (v_0 is the bound) if the
    lowest speed already runs at half the flange clearance or more, else '>' (v_max)."""
    v = np.asarray(speeds_kmh, dtype=float)
    s = np.asarray(rms_m, dtype=float)
    order = np.argsort(v)
    v, s = v[order], s[order]
    if s[-1] < JUMP_MIN_RATIO * s[0]:
        if s[0] >= 0.5 * flange_clearance_m:
            return float(v[0]), "<=", False
        return None, ">", False
    unstable = s >= 0.5 * (s[0] + s[-1])
    first = int(np.argmax(unstable))
    return float(v[first]), "", bool(not unstable[first:].all())


@dataclass
class RandomTrackResult:
    settings: RandomTrackSettings
    points: list[TrackPoint]

    def per_seed(self, mode: str) -> list[SeedCriticalSpeed]:
        clearance = load_vehicle(self.settings.vehicle).get("contact.flange_clearance_m")
        out = []
        for seed in self.settings.seeds:
            pts = sorted(
                (p for p in self.points if p.mode == mode and p.seed == seed),
                key=lambda p: p.speed_kmh,
            )
            kmh, bound, flagged = jump_critical_speed(
                [p.speed_kmh for p in pts], [p.wheelset_rms_m for p in pts], clearance
            )
            out.append(SeedCriticalSpeed(seed, kmh, bound, flagged))
        return out

    def summary(self, mode: str) -> tuple[float | None, float | None, float | None, str]:
        """(median, min, max) km/h over the seeds, bounds counted at the grid's ends, and
        the text the report prints (e.g. '240 (230-250)', '> 360')."""
        top = max(self.settings.speeds_kmh)
        values = []
        for sc in self.per_seed(mode):
            values.append(math.inf if sc.kmh is None else sc.kmh)
        if all(math.isinf(x) for x in values):
            return None, None, None, f"> {top:g}"
        med = float(np.median(values))
        lo, hi = float(np.min(values)), float(np.max(values))
        fmt = lambda x: f"> {top:g}" if math.isinf(x) else f"{x:g}"  # noqa: E731
        return med, lo, hi, f"{fmt(med)} ({fmt(lo)}–{fmt(hi)})"

    def flagged(self, mode: str) -> list[int]:
        """Seeds whose sweep is non-monotone (stable again above the jump)."""
        return [sc.seed for sc in self.per_seed(mode) if sc.non_monotone]


def random_track_items(settings: RandomTrackSettings) -> list[tuple]:
    """The independent runs: (mode, speed, seed, parameters, n_steps, tail_s)."""
    items = []
    for mode in settings.modes:
        for seed in settings.seeds:
            for speed in settings.speeds_kmh:
                params, n = mode_run(
                    settings.parameter_file,
                    settings.overrides,
                    mode,
                    settings.duration_s,
                    vehicle=settings.vehicle,
                    speed_kmh=float(speed),
                    excitation=excitation_with_seed(settings.excitation, seed),
                    nonlinear_contact=True,
                    initial_wheelset_lateral_m=0.0,
                )
                items.append((mode, float(speed), int(seed), params, n, settings.tail_s))
    return items


def _points(items: list[tuple]) -> list[TrackPoint]:
    """Worker: the statistic of several runs, advanced together in batches."""
    loops = [DirectLoop(item[3]) for item in items]
    alignments = [
        _track_alignment(loop, item[4], item[5]) for loop, item in zip(loops, items, strict=True)
    ]
    runs = run_direct_many(loops, [item[4] for item in items])
    out = []
    for item, track, (rec, _) in zip(items, alignments, runs, strict=True):
        mode, speed, seed = item[:3]
        cols = [
            i
            for i, name in enumerate(rec.dof_names)
            if name.startswith("wheelset") and name.endswith(".lateral")
        ]
        on_track = rec.arrays()["positions"][-len(track) :, cols] - track
        rms = float(np.max(np.sqrt(np.mean(on_track**2, axis=0))))
        out.append(TrackPoint(mode, speed, seed, rms))
    return out


def _track_alignment(loop: DirectLoop, n_steps: int, tail_s: float) -> np.ndarray:
    """Lateral alignment (m) under each wheelset over the last ``tail_s`` of a run not yet
    started: the statistic is the wheelset's displacement relative to the track."""
    sim = loop.rig.simulator
    n_tail = int(round(tail_s / sim.control_period_s))
    steps = np.arange(n_steps - n_tail, n_steps)
    distance = sim.distance_m + steps * sim.speed_mps * sim.control_period_s
    nw = len(sim.wheelset_names)
    return sim.excitation_inputs(distance, np.zeros(1))[:, 0, :nw]


def random_track_sweep(
    settings: RandomTrackSettings,
    *,
    scheduler: str | None = None,
    max_workers: int | None = None,
    progress: bool = True,
) -> RandomTrackResult:
    """Run the sweep of every mode and seed in ``settings`` (module docstring)."""
    items = random_track_items(settings)
    points = execute_batched(
        _points,
        items,
        scheduler=scheduler,
        max_workers=max_workers,
        progress=progress,
        description=f"random-track critical speed ({len(items)} runs)",
    )
    return RandomTrackResult(settings, points)
