"""Global (Sobol) sensitivity of stability indices over seed 002 Table 2 (seed 002 §2.3).

Variance-based first-order S_i and total S_Ti indices (seed 002 Eq. 3–10), estimated
with ``scipy.stats.sobol_indices`` (Saltelli 2010 estimators, bootstrap confidence
intervals). scipy rather than SALib: scipy is already a pinned dependency (1.17 / 1.15 on
Python 3.10), its estimator is the standard Saltelli/Jansen pair, and it accepts
pre-computed evaluations (``func={"f_A", "f_B", "f_AB"}``), so the n·(d + 2) model runs
can go through the campaign runner (process pool or Dask) instead of a serial callback;
SALib would add a dependency for the same estimator.

- Directly on the model where it is cheap: the overall linear critical speed
  (:func:`critical_speed_indices`), ~30 ms per evaluation.
- Time-domain indices (EN 14363 A_high at high conicity and speed, lateral Sperling
  W_low at low conicity, seed 002 Table 1) through a surrogate fitted on a Latin
  hypercube design of hardware-loop runs (:func:`time_domain_indices`, 300 runs as in
  seed 002 §2.3): a Gaussian process, an SVR or a quadratic response surface
  (rig_studies.surrogates), whichever has the better k-fold cross-validated Q²; the
  Sobol indices are then estimated on the surrogate, and withheld below Q2_MIN.

Parameters are sampled uniformly over the Table 2 ranges, on the linear scale. Table 2
values are applied to the per-element keys of the vehicle YAML (primary per axle box,
secondary lateral damping per damper, yaw damper = the equivalent element per bogie
side, as ``config/vehicles/high_speed_train.yaml`` reads them).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats
from scipy.stats import qmc

from rig_sim.core.stability import critical_speed
from rig_sim.core.vehicle import load_vehicle
from rig_studies.executors import execute, execute_batched
from rig_studies.reliability import Scenario, run_time_domain_many
from rig_studies.sensitivity import short_name
from rig_studies.surrogates import (
    Q2_MIN,
    SURROGATES,
    CrossValidation,
    cross_validate,
    learning_curve,
)

KMH = 3.6

# seed 002 Table 2: sampling ranges of the suspension parameters (SI)
TABLE2: dict[str, tuple[float, float]] = {
    "primary.longitudinal_stiffness_n_per_m": (10.0e6, 120.0e6),  # K_px 10–120 kN/mm
    "primary.lateral_stiffness_n_per_m": (3.0e6, 20.0e6),  # K_py 3–20 kN/mm
    "secondary.yaw_damper_damping_ns_per_m": (200.0e3, 2000.0e3),  # C_yd 200–2000 kN·s/m
    "secondary.yaw_damper_series_stiffness_n_per_m": (3.0e6, 20.0e6),  # K_yd 3–20 kN/mm
    "secondary.lateral_damping_ns_per_m": (10.0e3, 60.0e3),  # C_sy 10–60 kN·s/m
}
SEED002_FINDING = (
    "seed 002 §2.3 (Fig. 2a, SVR surrogate on 300 LHS runs): W_low is "
    "sensitive to K_px, C_yd, K_yd and C_sy, K_yd most; A_high is highly "
    "sensitive to K_yd and insensitive to the others"
)


# ------------------------------------------------------------------ Ishigami


def ishigami(x: np.ndarray, a: float = 7.0, b: float = 0.1) -> np.ndarray:
    """Ishigami function on x of shape (3, n) in [-π, π]³."""
    return np.sin(x[0]) + a * np.sin(x[1]) ** 2 + b * x[2] ** 4 * np.sin(x[0])


def ishigami_indices(a: float = 7.0, b: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Exact first-order and total Sobol indices of :func:`ishigami` (Ishigami & Homma 1990;
    Saltelli et al. 2008 §4.6): V = a²/8 + bπ⁴/5 + b²π⁸/18 + 1/2, V1 = (1 + bπ⁴/5)²/2,
    V2 = a²/8, V13 = 8b²π⁸/225."""
    pi4 = math.pi**4
    V = a * a / 8 + b * pi4 / 5 + b * b * pi4 * pi4 / 18 + 0.5
    V1 = 0.5 * (1 + b * pi4 / 5) ** 2
    V2 = a * a / 8
    V13 = 8 * b * b * pi4 * pi4 / 225
    return np.array([V1, V2, 0.0]) / V, np.array([V1 + V13, V2, V13]) / V


# ------------------------------------------------------------------ estimator


@dataclass
class SobolResult:
    """First-order and total indices per parameter, with bootstrap confidence intervals."""

    names: list[str]
    first_order: np.ndarray
    total_order: np.ndarray
    first_ci: np.ndarray  # (d, 2)
    total_ci: np.ndarray  # (d, 2)
    n_base: int
    n_evaluations: int
    output: str = ""
    variance: float = math.nan
    mean: float = math.nan
    notes: list[str] = field(default_factory=list)

    def ranking(self) -> list[str]:
        return [self.names[i] for i in np.argsort(-self.total_order)]

    def as_dict(self) -> dict:
        return {
            "output": self.output,
            "names": self.names,
            "first_order": self.first_order.tolist(),
            "total_order": self.total_order.tolist(),
            "first_ci": self.first_ci.tolist(),
            "total_ci": self.total_ci.tolist(),
            "n_base": self.n_base,
            "n_evaluations": self.n_evaluations,
            "mean": self.mean,
            "variance": self.variance,
            "notes": self.notes,
        }


def saltelli_points(d: int, n: int, seed: int = 0) -> np.ndarray:
    """Unit-cube points [A; B; AB_1 … AB_d] (n·(d + 2), d): A and B the two halves of a
    scrambled 2d-dimensional Sobol sequence, AB_i = A with column i from B (the design
    ``scipy.stats.sobol_indices`` builds internally)."""
    if n < 2 or n & (n - 1):
        raise ValueError(f"n must be a power of 2 >= 2, got {n}")
    base = qmc.Sobol(2 * d, scramble=True, seed=seed).random(n)
    A, B = base[:, :d], base[:, d:]
    AB = np.tile(A, (d, 1, 1))
    for i in range(d):
        AB[i, :, i] = B[:, i]
    return np.vstack([A, B, AB.reshape(d * n, d)])


def sobol_from_evaluations(
    y: np.ndarray,
    d: int,
    n: int,
    names: Sequence[str] | None = None,
    output: str = "",
    confidence: float = 0.95,
    n_resamples: int = 500,
    seed: int = 0,
) -> SobolResult:
    """Indices from model values ``y`` at :func:`saltelli_points` (same order), by
    ``scipy.stats.sobol_indices`` (Saltelli 2010), bootstrap percentile intervals."""
    y = np.asarray(y, dtype=float).ravel()
    if y.size != n * (d + 2):
        raise ValueError(f"expected {n * (d + 2)} evaluations, got {y.size}")
    if not np.isfinite(y).all():
        raise ValueError("model values must be finite (censor or drop non-finite runs first)")
    fA, fB, fAB = y[:n], y[n : 2 * n], y[2 * n :].reshape(d, n)
    res = stats.sobol_indices(
        func={"f_A": fA[None, :], "f_B": fB[None, :], "f_AB": fAB[:, None, :]}, n=n
    )
    first = np.asarray(res.first_order).ravel()
    total = np.asarray(res.total_order).ravel()
    fci = tci = np.full((d, 2), math.nan)
    try:
        if n_resamples <= 0:
            raise RuntimeError("bootstrap skipped")
        boot = res.bootstrap(confidence_level=confidence, n_resamples=n_resamples)
        fci = np.column_stack(
            [
                np.ravel(boot.first_order.confidence_interval.low),
                np.ravel(boot.first_order.confidence_interval.high),
            ]
        )
        tci = np.column_stack(
            [
                np.ravel(boot.total_order.confidence_interval.low),
                np.ravel(boot.total_order.confidence_interval.high),
            ]
        )
    except RuntimeError:
        pass
    names = list(names) if names is not None else [f"x{i + 1}" for i in range(d)]
    both = np.concatenate([fA, fB])
    return SobolResult(
        names, first, total, fci, tci, n, int(y.size), output, float(both.var()), float(both.mean())
    )


def sobol_indices_of(
    func: Callable[[np.ndarray], np.ndarray],
    bounds: Sequence[tuple[float, float]],
    n: int,
    *,
    names: Sequence[str] | None = None,
    seed: int = 0,
    output: str = "",
    evaluate: Callable[[np.ndarray], np.ndarray] | None = None,
    n_resamples: int = 500,
) -> SobolResult:
    """Sobol indices of ``func`` (vectorised: X of shape (m, d) → (m,)) for independent
    uniform inputs on ``bounds``; ``evaluate`` replaces the direct call (e.g. a parallel
    map over points)."""
    d = len(bounds)
    lo = np.array([b[0] for b in bounds], dtype=float)
    hi = np.array([b[1] for b in bounds], dtype=float)
    U = saltelli_points(d, n, seed)
    X = lo + U * (hi - lo)
    y = evaluate(X) if evaluate is not None else func(X)
    return sobol_from_evaluations(
        np.asarray(y), d, n, names, output, seed=seed, n_resamples=n_resamples
    )


# ------------------------------------------------------- critical speed directly


def _critical_speed_point(item: tuple) -> float:

    vehicle, keys, row, v_max = item
    vc = critical_speed(
        vehicle.with_overrides(dict(zip(keys, map(float, row), strict=True))), 5.0, v_max
    )
    return v_max if math.isnan(vc) else vc  # stable up to v_max: censored at v_max


def critical_speed_indices(
    vehicle="high_speed_train",
    ranges: Mapping[str, tuple[float, float]] | None = None,
    n: int = 256,
    *,
    seed: int = 0,
    v_max: float = 600.0,
    scheduler=None,
    max_workers: int | None = None,
    progress: bool = False,
) -> SobolResult:
    """Sobol indices of the overall linear critical speed (km/h) over ``ranges``
    (default seed 002 Table 2); n·(d + 2) eigenvalue searches through the campaign runner."""

    ranges = dict(TABLE2 if ranges is None else ranges)
    veh = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    keys = list(ranges)
    censored = [0]

    def evaluate(X: np.ndarray) -> np.ndarray:
        items = [(veh, keys, row, v_max) for row in X]
        y = np.array(
            execute(
                _critical_speed_point,
                items,
                scheduler=scheduler,
                max_workers=max_workers,
                progress=progress,
                description="Sobol, critical speed",
            )
        )
        censored[0] = int(np.count_nonzero(y >= v_max))
        return y * KMH

    t0 = time.perf_counter()
    res = sobol_indices_of(
        None,
        [ranges[k] for k in keys],
        n,
        names=keys,
        seed=seed,
        output="linear critical speed (km/h)",
        evaluate=evaluate,
    )
    res.notes.append(
        f"{censored[0]} of {res.n_evaluations} points stable up to "
        f"{v_max * KMH:.0f} km/h (censored there)"
    )
    res.notes.append(f"wall time {time.perf_counter() - t0:.1f} s")
    return res


# ------------------------------------------------------------------ surrogates


# ---------------------------------------------------------- time-domain indices


@dataclass
class SurrogateStudy:
    """Sobol indices of one time-domain index through a cross-validated surrogate."""

    output: str
    metric: str
    design: np.ndarray  # (n_train, d) parameter values
    values: np.ndarray  # (n_train,) index values
    cv: dict[str, CrossValidation]
    chosen: str
    sobol: SobolResult
    scenario: dict
    wall_time_s: float = 0.0
    learning_curve: list[tuple[int, float]] = field(default_factory=list)  # (n, CV Q²)
    log_output: bool = False  # the surrogate fits ln(index)
    inert: list[str] = field(default_factory=list)  # sampled keys that do not reach the loop

    @property
    def trusted(self) -> bool:
        """The chosen surrogate's CV Q² reaches Q2_MIN: its indices may be read."""
        q2 = self.cv[self.chosen].q2
        return math.isfinite(q2) and q2 >= Q2_MIN


def _time_points(chunk: list[tuple]) -> list[dict]:
    """A chunk of design points run together in the batched kernel (same scenario)."""

    return run_time_domain_many([params for params, _scenario in chunk], chunk[0][1])


# Fit ln(index) by default where the index spans an order of magnitude: A_high runs from
# ~2 m/s² (stable) to ~40 (hunting) over Table 2; W_low stays within 2.2-2.6. Measured on
# 300 runs x 5 s: GP CV Q² 0.83 on A_high, 0.91 on ln A_high; 0.98 on W_low either way.
LOG_OUTPUT = {"A_high": True, "W_low": False}

# training sizes of the learning curve (plus the full design)
LEARNING_SIZES = (50, 100, 150, 200, 250)


# seed 002 Table 1: W_low at 250 km/h and conicity 0.03, A_high at 400 km/h and 0.52
def default_time_scenarios(
    duration_s: float = 5.0,
    vehicle: str = "high_speed_train",
    overrides: Mapping[str, float] | None = None,
):
    """Scenarios of seed 002 Table 1 on the rig and the metric each one reads."""

    def fixed(conicity):
        o = dict(overrides or {})
        o["contact.conicity"] = conicity
        return tuple(sorted(o.items()))

    return {
        "A_high": (
            Scenario(
                vehicle=vehicle,
                speed_kmh=400.0,
                duration_s=duration_s,
                discard_s=0.3,
                excitation="random_german_low",
                strategy="passive_on",
                initial_wheelset_lateral_m=0.003,
                overrides=fixed(0.52),
                linear_critical_speed=False,
            ),
            "en14363_rms_mps2",
        ),
        "W_low": (
            Scenario(
                vehicle=vehicle,
                speed_kmh=250.0,
                duration_s=duration_s,
                discard_s=0.3,
                excitation="random_german_low",
                strategy="passive_on",
                overrides=fixed(0.03),
                linear_critical_speed=False,
            ),
            "sperling_lateral",
        ),
    }


def time_domain_indices(
    output: str = "A_high",
    *,
    scenario=None,
    metric: str | None = None,
    ranges: Mapping[str, tuple[float, float]] | None = None,
    n_train: int = 300,
    n_sobol: int = 4096,
    folds: int = 5,
    surrogate: str = "auto",
    seed: int = 0,
    duration_s: float = 5.0,
    log_output: bool | None = None,
    scheduler=None,
    max_workers: int | None = None,
    progress: bool = False,
) -> SurrogateStudy:
    """LHS design of ``n_train`` hardware-loop runs → surrogate (GP or quadratic, chosen
    by k-fold Q² when ``surrogate="auto"``) → Sobol indices on the surrogate.
    ``log_output`` fits (and decomposes the variance of) ln(index): a hunting index that
    jumps by an order of magnitude between stable and hunting runs is smoother in log.
    None: :data:`LOG_OUTPUT` of the output."""

    if log_output is None:
        log_output = LOG_OUTPUT.get(output, False)
    ranges = dict(TABLE2 if ranges is None else ranges)
    if scenario is None:
        scenario, default_metric = default_time_scenarios(duration_s)[output]
        metric = metric or default_metric
    if metric is None:
        raise ValueError("metric is required with a custom scenario")
    keys = list(ranges)
    lo = np.array([ranges[k][0] for k in keys])
    hi = np.array([ranges[k][1] for k in keys])
    t0 = time.perf_counter()
    U = qmc.LatinHypercube(len(keys), seed=seed).random(n_train)
    X = lo + U * (hi - lo)
    items = [(dict(zip(keys, map(float, row), strict=True)), scenario) for row in X]
    outs = execute_batched(
        _time_points,
        items,
        scheduler=scheduler,
        max_workers=max_workers,
        progress=progress,
        description=f"{output} design",
    )
    y = np.array([float(o.get(metric, math.nan)) for o in outs])
    ok = np.isfinite(y)
    if ok.sum() < 10:
        raise ValueError(f"only {int(ok.sum())} finite {metric} values in the design")
    if log_output:
        ok &= y > 0
    Uo, yo = U[ok], (np.log(y[ok]) if log_output else y[ok])
    names = list(SURROGATES) if surrogate == "auto" else [surrogate]
    cv = {s: cross_validate(SURROGATES[s], Uo, yo, folds, seed) for s in names}
    chosen = max(cv, key=lambda s: -math.inf if math.isnan(cv[s].q2) else cv[s].q2)
    curve = learning_curve(SURROGATES[chosen], Uo, yo, LEARNING_SIZES + (len(yo),), folds, seed)
    model = SURROGATES[chosen]().fit(Uo, yo)
    sob = sobol_indices_of(
        model.predict,
        [(0.0, 1.0)] * len(keys),
        n_sobol,
        names=keys,
        seed=seed,
        output=f"{output}: {'ln ' if log_output else ''}{metric} (surrogate)",
    )
    sob.notes.append(
        f"surrogate {model.name}, {folds}-fold CV Q² = {cv[chosen].q2:.3f}, "
        f"RMSE = {cv[chosen].rmse:.3g}; {int((~ok).sum())} non-finite runs dropped"
    )
    return SurrogateStudy(
        output,
        metric,
        X,
        y,
        cv,
        chosen,
        sob,
        scenario.as_dict(),
        time.perf_counter() - t0,
        curve,
        log_output,
        inert_parameters(scenario, metric, ranges),
    )


# ---------------------------------------------------------------------- plots


def plot_indices(results: Sequence[SobolResult], path, title: str = "") -> None:
    """Bar chart of first-order and total indices (with bootstrap CIs) per output."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(5.5 * len(results), 4.3), squeeze=False)
    for ax, r in zip(axes[0], results, strict=True):
        x = np.arange(len(r.names))
        for off, vals, ci, lab in (
            (-0.2, r.first_order, r.first_ci, "first order S_i"),
            (0.2, r.total_order, r.total_ci, "total S_Ti"),
        ):
            err = None
            if np.isfinite(ci).all():
                err = np.vstack(
                    [np.clip(vals - ci[:, 0], 0, None), np.clip(ci[:, 1] - vals, 0, None)]
                )
            ax.bar(x + off, vals, 0.4, yerr=err, capsize=3, label=lab)
        ax.set_xticks(x, [short_name(n) for n in r.names])
        ax.set_xlabel("suspension parameter (seed 002 Table 2)")
        ax.set_ylabel("Sobol index (-)")
        ax.set_title(r.output, fontsize=10)
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title or "Sobol sensitivity indices (bars: 95 % bootstrap intervals)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_cv(study: SurrogateStudy, path) -> None:
    """Cross-validated predictions against the hardware-loop values, per surrogate, and
    the chosen surrogate's learning curve (CV Q² against the number of training runs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = np.isfinite(study.values) & (study.values > 0 if study.log_output else True)
    y = np.log(study.values[ok]) if study.log_output else study.values[ok]
    label = f"ln {study.metric}" if study.log_output else study.metric
    fig, (ax, lc) = plt.subplots(1, 2, figsize=(10.5, 4.8))
    for cv in study.cv.values():
        ax.plot(y, cv.predictions, "o", ms=3, label=f"{cv.surrogate}: Q² = {cv.q2:.3f}")
    lim = [float(y.min()), float(y.max())]
    ax.plot(lim, lim, "k--", lw=1, label="y = x")
    ax.set_xlabel(f"{label}, hardware-loop run")
    ax.set_ylabel(f"{label}, {next(iter(study.cv.values())).folds}-fold CV prediction")
    ax.set_title(f"Surrogate cross-validation — {study.output}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    if study.learning_curve:
        n, q2 = zip(*study.learning_curve, strict=True)
        lc.plot(n, q2, "o-", label=study.cv[study.chosen].surrogate)
    lc.axhline(Q2_MIN, color="r", ls="--", lw=1, label=f"Q² = {Q2_MIN} (indices withheld below)")
    lc.set_xlabel("training runs")
    lc.set_ylabel("CV Q²")
    lc.set_ylim(min(0.0, *(q for _, q in study.learning_curve)) if study.learning_curve else 0, 1)
    lc.set_title("Learning curve")
    lc.grid(True, alpha=0.3)
    lc.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def sobol_table(r: SobolResult) -> list[str]:

    lines = [
        f"**{r.output}** — mean {r.mean:.4g}, variance {r.variance:.4g}, base n = "
        f"{r.n_base}, {r.n_evaluations} evaluations",
        "",
        "| parameter | key | range | S_i [95 % CI] | S_Ti [95 % CI] |",
        "|---|---|---|---|---|",
    ]
    for i, name in enumerate(r.names):
        rng = TABLE2.get(name)
        rs = f"{rng[0]:.3g}–{rng[1]:.3g}" if rng else ""
        lines.append(
            f"| {short_name(name)} | `{name}` | {rs} | {r.first_order[i]:.3f} "
            f"[{r.first_ci[i, 0]:.3f}, {r.first_ci[i, 1]:.3f}] | {r.total_order[i]:.3f} "
            f"[{r.total_ci[i, 0]:.3f}, {r.total_ci[i, 1]:.3f}] |"
        )
    for note in r.notes:
        lines.append(f"\n_{note}_")
    lines.append("")
    return lines


# seed 002 §2.3 on Fig. 2a, in its own words (the bar heights are not given as numbers)
SEED002_FIG2A = {
    "W_low": {"Kpx": "sensitive", "Kpy": "not named", "Cyd": "sensitive",
              "Kyd": "most sensitive", "Csy": "sensitive"},
    "A_high": {"Kpx": "insensitive", "Kpy": "insensitive", "Cyd": "insensitive",
               "Kyd": "highly sensitive", "Csy": "insensitive"},
}  # fmt: skip


def inert_parameters(scenario, metric: str, ranges: Mapping[str, tuple[float, float]]):
    """The sampled keys whose two ends of range give the same index to the last bit, the
    others at mid-range: parameters the loop does not contain (e.g. C_sy, the passive
    lateral damper the MR dampers replace). 2 runs per key."""
    mid = {k: 0.5 * (lo + hi) for k, (lo, hi) in ranges.items()}
    sets = [{**mid, key: end} for key in ranges for end in ranges[key]]
    values = [o.get(metric, math.nan) for o in run_time_domain_many(sets, scenario)]
    return [key for i, key in enumerate(ranges) if values[2 * i] == values[2 * i + 1]]


def surrogate_section(st: SurrogateStudy) -> list[str]:
    """Markdown for one time-domain output: the CV table and learning curve, then the
    Sobol indices beside seed 002 Fig. 2a, or, below Q2_MIN, why they are withheld."""
    q2 = st.cv[st.chosen].q2
    lines = [
        f"**{st.output}** ({'ln ' if st.log_output else ''}{st.metric}) scenario: "
        + ", ".join(f"{k} = {v}" for k, v in st.scenario.items()),
        "",
        "| surrogate | folds | CV Q² | CV RMSE |",
        "|---|---|---|---|",
        *[
            f"| {cv.surrogate} | {cv.folds} | {cv.q2:.3f} | {cv.rmse:.4g} |"
            for cv in st.cv.values()
        ],
        "",
        f"Chosen: {st.cv[st.chosen].surrogate}; {len(st.values)} runs in {st.wall_time_s:.1f} s. "
        "Learning curve (training runs: CV Q²): "
        + ", ".join(f"{n}: {q:.3f}" for n, q in st.learning_curve)
        + ".",
        "",
    ]
    if not st.trusted:
        return lines + [
            f"**Sobol indices withheld**: the best surrogate's CV Q² is {q2:.3f}, below "
            f"{Q2_MIN}; it explains too little of the held-out runs for its variance "
            "decomposition to mean anything. More training runs (`--train`) help while the "
            "learning curve still rises; longer runs (`--duration`) while the index itself "
            "is still settling.",
            "",
        ]
    lines += sobol_table(st.sobol)
    ours = {short_name(n): (st.sobol.total_order[i], st.sobol.total_ci[i])
            for i, n in enumerate(st.sobol.names)}  # fmt: skip
    seed = SEED002_FIG2A.get(st.output, {})
    lines += [
        f"Side by side with seed 002 Fig. 2a ({st.output}):",
        "",
        "| parameter | ours S_Ti [95 % CI] | ours rank | seed 002 Fig. 2a |",
        "|---|---|---|---|",
    ]
    ranked = [short_name(n) for n in st.sobol.ranking()]
    for name, (s, ci) in ours.items():
        lines.append(f"| {name} | {s:.3f} [{ci[0]:.3f}, {ci[1]:.3f}] | {ranked.index(name) + 1} "
                     f"| {seed.get(name, '—')} |")  # fmt: skip
    for key in st.inert:
        why = (
            " On the rig the secondary lateral dampers are the MR dampers, which take the "
            "passive damper's place"
            if key == "secondary.lateral_damping_ns_per_m"
            else ""
        )
        lines.append(
            f"\n_{short_name(key)} (`{key}`) does not reach the loop: both ends of its range "
            f"give the same index to the last bit.{why}; its S_Ti is 0 by construction, not "
            "a finding about the vehicle._"
        )
    return lines + [""]
