"""Monte Carlo uncertainty and reliability of the suspension (seed 003 §3.6, §4.3).

Suspension parameters are drawn independently from normal distributions with a
standard deviation of 15 % of nominal (seed 003 §3.6), truncated at their physical
bounds (default [0, ∞): a stiffness or damping cannot be negative; at 15 % the bound
sits 6.7 σ below the mean, so the truncation removes ~1e-11 of the mass). Each sample
is one time-domain run of the hardware loop (``rig_loop.direct.DirectLoop``) on the
rollers, through the campaign runner (``rig_studies.executors.execute``: process pool,
or Dask when a scheduler is given). Per run the indices of REFERENCE.md §3:

- ``y_over_q`` — max |Y|/Q (Nadal, limit 0.8, seed 003 §3.5.3); Y is the lateral
  contact force of a wheelset (both wheels), Q the static *wheel* load: conservative
  (all of the axle's lateral force on one wheel) and without dynamic unloading;
- ``sperling_lateral`` — spectral lateral Sperling index of the carbody (max over the
  carbody accelerometers), limit 2.5 ("excellent", seed 002 §2.1);
- ``peak_carbody_accel_mps2`` — max |carbody lateral acceleration|, limit 2.5 m/s²
  (UIC 518 via seed 003 §3.5.2; the raw peak, more severe than the standard's filtered
  0.15/99.85 % quantile statistic, which needs longer records);
- ``peak_bogie_accel_mps2`` — max |bogie-frame lateral acceleration| (no limit; seed 000
  §7.3 quotes it in g);
- ``en14363_rms_mps2`` / ``hunting_alarm`` — EN 14363 simplified sliding RMS (f0 ± 2 Hz,
  100 m windows) of the bogie-frame accelerations, alarm when above (12 − m_b/5)/2;
- ``critical_speed_kmh`` — linear critical speed of the sampled vehicle (cheap, exact).

The probability of exceeding each limit is k/N with a **Wilson score** 95 % interval
(:func:`wilson_interval`): its coverage stays close to nominal for small p and it does
not collapse to a zero-width interval when no run exceeds; Clopper–Pearson
(:func:`clopper_pearson_interval`) is provided too and is conservative (coverage ≥ 95 %,
wider). Results depend only on the seed, never on the executor: every sample is drawn
up front from ``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy import stats

from rig_common import metrics
from rig_loop.composition import loop_parameters
from rig_loop.direct import DirectLoop
from rig_loop.ensemble import parsed_once, run_direct, run_direct_many
from rig_sim.core.rig_station import bogie_mass_kg
from rig_sim.core.stability import critical_speed
from rig_sim.core.vehicle import build_model, load_vehicle
from rig_studies.executors import execute, execute_batched
from rig_studies.sensitivity import short_name, suspension_keys

KMH = 3.6
DEFAULT_REL_STD = 0.15  # seed 003 §3.6

# metric -> (limit, label with unit); exceedance is value > limit (alarm: value is 0/1)
LIMITS: dict[str, tuple[float, str]] = {
    "y_over_q": (0.8, "Y/Q (-)"),
    "sperling_lateral": (2.5, "lateral Sperling index Wz (-)"),
    "peak_carbody_accel_mps2": (2.5, "peak carbody lateral acceleration (m/s²)"),
    "hunting_alarm": (0.5, "EN 14363 hunting alarm (0/1)"),
    "linearly_unstable": (0.5, "linear critical speed <= operating speed (0/1)"),
}
METRIC_LABELS: dict[str, str] = {
    "y_over_q": "max Y/Q (-)",
    "sperling_lateral": "lateral Sperling index Wz (-)",
    "peak_carbody_accel_mps2": "peak carbody lateral acceleration (m/s²)",
    "peak_bogie_accel_mps2": "peak bogie-frame lateral acceleration (m/s²)",
    "en14363_rms_mps2": "EN 14363 max sliding RMS (m/s²)",
    "hunting_alarm": "EN 14363 hunting alarm (0/1)",
    "critical_speed_kmh": "linear critical speed (km/h)",
    "linearly_unstable": "linearly unstable at the operating speed (0/1)",
}


# ------------------------------------------------------------ confidence intervals


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion k/n."""
    if n <= 0:
        raise ValueError(f"n must be > 0, got {n}")
    if not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    z = float(stats.norm.ppf(0.5 + confidence / 2))
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return lo, hi


def clopper_pearson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper–Pearson) interval for k/n: conservative, coverage >= confidence."""
    if n <= 0 or not 0 <= k <= n:
        raise ValueError(f"need n > 0 and 0 <= k <= n, got k={k}, n={n}")
    a = 1 - confidence
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


@dataclass(frozen=True)
class Exceedance:
    metric: str
    limit: float
    count: int
    n: int
    probability: float
    ci_low: float
    ci_high: float
    method: str = "wilson"


def exceedance(
    values: Sequence[float],
    limit: float,
    confidence: float = 0.95,
    method: str = "wilson",
    metric: str = "",
) -> Exceedance:
    """P(value > limit) = k/n over the finite values, with its confidence interval."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    n = int(v.size)
    if n == 0:
        return Exceedance(metric, limit, 0, 0, math.nan, math.nan, math.nan, method)
    k = int(np.count_nonzero(v > limit))
    ci = {"wilson": wilson_interval, "clopper_pearson": clopper_pearson_interval}[method]
    lo, hi = ci(k, n, confidence)
    return Exceedance(metric, float(limit), k, n, k / n, lo, hi, method)


def convergence(
    values: Sequence[float], limit: float, confidence: float = 0.95, n_points: int = 40
) -> dict[str, np.ndarray]:
    """Running exceedance probability, its Wilson interval and the running mean vs N."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        raise ValueError("no finite values")
    ns = np.unique(np.round(np.geomspace(min(10, v.size), v.size, n_points)).astype(int))
    exc = np.cumsum(v > limit)
    p, lo, hi, mean = [], [], [], []
    csum = np.cumsum(v)
    for n in ns:
        k = int(exc[n - 1])
        a, b = wilson_interval(k, int(n), confidence)
        p.append(k / n)
        lo.append(a)
        hi.append(b)
        mean.append(csum[n - 1] / n)
    return {
        "n": ns,
        "p": np.array(p),
        "ci_low": np.array(lo),
        "ci_high": np.array(hi),
        "mean": np.array(mean),
    }


# ----------------------------------------------------------------- sampling


def sample_parameters(
    nominal: Mapping[str, float],
    n: int,
    *,
    rel_std: float = DEFAULT_REL_STD,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    seed: int = 0,
) -> np.ndarray:
    """(n, d) samples, column j ~ N(nominal_j, (rel_std·nominal_j)²) truncated at
    ``bounds[key]`` (default [0, ∞)). Depends only on ``seed`` (numpy default_rng)."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if rel_std <= 0:
        raise ValueError(f"rel_std must be > 0, got {rel_std}")
    rng = np.random.default_rng(seed)
    keys = list(nominal)
    out = np.empty((n, len(keys)))
    u = rng.random((n, len(keys)))  # inverse-CDF sampling: reproducible, one stream
    for j, key in enumerate(keys):
        mu = float(nominal[key])
        if not math.isfinite(mu) or mu == 0:
            raise ValueError(f"nominal {key} must be finite and non-zero, got {mu}")
        sd = abs(rel_std * mu)
        lo, hi = (bounds or {}).get(key, (0.0, math.inf))
        if not lo < mu < hi:
            raise ValueError(f"nominal {key}={mu} outside its bounds [{lo}, {hi}]")
        a, b = (lo - mu) / sd, (hi - mu) / sd
        out[:, j] = stats.truncnorm.ppf(u[:, j], a, b, loc=mu, scale=sd)
    return out


@dataclass
class MonteCarloResult:
    """Samples, per-run metric values and exceedances of a Monte Carlo study."""

    keys: list[str]
    nominal: dict[str, float]
    samples: np.ndarray  # (n, d)
    outputs: list[dict[str, float]]
    rel_std: float
    seed: int
    wall_time_s: float = 0.0
    executor: str = ""
    settings: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.outputs)

    def metric(self, name: str) -> np.ndarray:
        return np.array([float(o.get(name, math.nan)) for o in self.outputs])

    def metrics(self) -> list[str]:
        names: list[str] = []
        for o in self.outputs:
            for k in o:
                if k not in names:
                    names.append(k)
        return names

    def exceedances(
        self,
        limits: Mapping[str, tuple[float, str]] | None = None,
        confidence: float = 0.95,
        method: str = "wilson",
    ) -> list[Exceedance]:
        limits = LIMITS if limits is None else limits
        return [
            exceedance(self.metric(m), lim, confidence, method, m)
            for m, (lim, _label) in limits.items()
            if m in self.metrics()
        ]

    def summary(self, name: str) -> dict[str, float]:
        v = self.metric(name)
        v = v[np.isfinite(v)]
        if v.size == 0:
            return {"n": 0}
        q = np.quantile(v, [0.05, 0.5, 0.95])
        return {
            "n": int(v.size),
            "mean": float(v.mean()),
            "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
            "min": float(v.min()),
            "p05": float(q[0]),
            "median": float(q[1]),
            "p95": float(q[2]),
            "max": float(v.max()),
        }


def _mc_item(item: tuple) -> dict[str, float]:
    fn, keys, row, context = item
    return fn(dict(zip(keys, (float(x) for x in row), strict=True)), context)


def _mc_batch(chunk: list[tuple]) -> list[dict[str, float]]:
    """A contiguous chunk of samples evaluated by one call of the batched response."""
    fn_many, keys, _row, context = chunk[0]
    sets = [dict(zip(keys, (float(x) for x in row), strict=True)) for _f, _k, row, _c in chunk]
    return fn_many(sets, context)


def monte_carlo(
    fn: Callable[[dict[str, float], Any], dict[str, float]],
    nominal: Mapping[str, float],
    n: int,
    *,
    context: Any = None,
    rel_std: float = DEFAULT_REL_STD,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    seed: int = 0,
    scheduler=None,
    max_workers: int | None = None,
    progress: bool = False,
    fn_many: Callable[[list[dict[str, float]], Any], list[dict[str, float]]] | None = None,
) -> MonteCarloResult:
    """Draw ``n`` parameter sets (:func:`sample_parameters`) and evaluate
    ``fn(parameters, context) -> {metric: value}`` on each through the campaign runner.
    ``fn_many(list of parameters, context)``, if given, evaluates a chunk at once (the
    batched kernel) and must give what ``fn`` gives for each. Both must be module-level
    (picklable) functions."""

    keys = list(nominal)
    samples = sample_parameters(nominal, n, rel_std=rel_std, bounds=bounds, seed=seed)
    t0 = time.perf_counter()
    run = dict(scheduler=scheduler, max_workers=max_workers, progress=progress)
    if fn_many is None:
        items = [(fn, keys, row, context) for row in samples]
        outputs = execute(_mc_item, items, description="monte carlo", **run)
    else:
        items = [(fn_many, keys, row, context) for row in samples]
        outputs = execute_batched(_mc_batch, items, description="monte carlo", **run)
    wall = time.perf_counter() - t0
    if scheduler is not None:
        executor = "dask"
    elif max_workers == 1:
        executor = "one process"
    else:
        executor = "process pool"
    return MonteCarloResult(
        keys,
        {k: float(nominal[k]) for k in keys},
        samples,
        list(outputs),
        rel_std,
        seed,
        wall,
        executor,
    )


# ----------------------------------------------------- time-domain evaluation


@dataclass(frozen=True)
class Scenario:
    """One time-domain run on the rig: vehicle, speed, excitation, control, duration.

    ``overrides`` fixed for every run (e.g. ``{"contact.conicity": 0.52}``); the sampled
    parameters are applied on top."""

    vehicle: str = "high_speed_train"
    speed_kmh: float = 300.0
    duration_s: float = 3.0
    discard_s: float = 0.5  # start-up transient dropped before the indices
    excitation: str = "random_german_low"
    strategy: str = "passive_on"
    control_period_s: float = 0.001
    physics_substeps: int = 4
    initial_wheelset_lateral_m: float = 0.0
    overrides: tuple[tuple[str, float], ...] = ()
    linear_critical_speed: bool = True

    def as_dict(self) -> dict:
        d = asdict(self)
        d["overrides"] = dict(self.overrides)
        return d


def _safe(fn: Callable[[], float]) -> float:
    try:
        return float(fn())
    except ValueError:
        return math.nan


def run_time_domain(parameters: Mapping[str, float], scenario: Scenario) -> dict[str, float]:
    """One hardware-loop run of ``scenario`` with ``parameters`` and its indices (module doc)."""

    loop, vehicle = _time_domain_loop(parameters, scenario)
    n_steps = _time_domain_steps(loop, scenario)
    return _time_domain_indices(run_direct(loop, n_steps).arrays(), vehicle, scenario, loop)


def run_time_domain_many(
    parameter_sets: Sequence[Mapping[str, float]], scenario: Scenario
) -> list[dict[str, float]]:
    """:func:`run_time_domain` of each parameter set, the runs advanced together in the
    batched kernel (ensemble.run_direct_many): the same indices, bit for bit, at the
    ensemble's rate (issue 18, item 1)."""

    with parsed_once():
        built = [_time_domain_loop(p, scenario) for p in parameter_sets]
    loops = [loop for loop, _vehicle in built]
    runs = run_direct_many(loops, [_time_domain_steps(loop, scenario) for loop in loops])
    return [
        _time_domain_indices(recording.arrays(), vehicle, scenario, loop)
        for (recording, _wall), (loop, vehicle) in zip(runs, built, strict=True)
    ]


def _time_domain_loop(parameters: Mapping[str, float], scenario: Scenario):
    """The fresh DirectLoop of one run and its vehicle (sampled parameters applied in
    memory: Vehicle.with_overrides validates each, as a vehicle file would be)."""

    overrides = dict(scenario.overrides)
    overrides.update(parameters)
    vehicle = load_vehicle(scenario.vehicle, overrides)
    period_s = scenario.control_period_s
    parameters_by_node = loop_parameters(
        overrides={
            "rig_sim": {
                "vehicle": scenario.vehicle,  # the label: the run uses ``vehicle`` itself
                "speed_kmh": float(scenario.speed_kmh),
                "excitation": scenario.excitation,
                "control_period_s": period_s,
                "physics_substeps": int(scenario.physics_substeps),
                "initial_wheelset_lateral_m": scenario.initial_wheelset_lateral_m,
            },
            "damper_ctrl": {"strategy": scenario.strategy, "control_period_s": period_s},
            "current_driver": {"control_period_s": period_s},
        }
    )
    return DirectLoop(parameters_by_node, vehicle=vehicle), vehicle


def _time_domain_steps(loop, scenario: Scenario) -> int:
    return int(round(scenario.duration_s * (1.0 / loop.period_s)))


def _time_domain_indices(rec: dict, vehicle, scenario: Scenario, loop) -> dict[str, float]:
    """The indices of one run's recorded arrays (module doc)."""

    fs = 1.0 / loop.period_s
    n_steps = _time_domain_steps(loop, scenario)
    n0 = min(int(round(scenario.discard_s * fs)), n_steps - 16)
    bogie = rec["bogie_frame_lateral_accel"][n0:]
    car = rec["carbody_lateral_accel"][n0:]
    lat = rec["lateral_contact_force"][n0:]
    speed = float(scenario.speed_kmh) / KMH
    wheel_load = build_model(vehicle).contacts[0].axle_load_n / 2.0
    out: dict[str, float] = {}
    finite = bool(np.isfinite(bogie).all() and np.isfinite(car).all() and np.isfinite(lat).all())
    if not finite:
        nan_keys = (
            "y_over_q",
            "sperling_lateral",
            "peak_carbody_accel_mps2",
            "peak_bogie_accel_mps2",
            "en14363_rms_mps2",
        )
        out.update(dict.fromkeys(nan_keys, math.nan))
        out["hunting_alarm"] = 1.0
    else:
        out["y_over_q"] = float(metrics.nadal_y_over_q(lat, wheel_load).max())
        out["sperling_lateral"] = max(
            _safe(lambda c=c: metrics.sperling_index(car[:, c], fs, "lateral"))
            for c in range(car.shape[1])
        )
        out["peak_carbody_accel_mps2"] = float(np.abs(car).max())
        out["peak_bogie_accel_mps2"] = float(np.abs(bogie).max())
        mb = bogie_mass_kg(vehicle)
        rms = [
            _safe(lambda c=c: metrics.en14363_simplified(bogie[:, c], fs, speed, mb).max_rms_mps2)
            for c in range(bogie.shape[1])
        ]
        rms = [r for r in rms if math.isfinite(r)]
        out["en14363_rms_mps2"] = max(rms) if rms else math.nan
        out["hunting_alarm"] = (
            float(out["en14363_rms_mps2"] > metrics.en14363_limit_mps2(mb)) if rms else math.nan
        )
    if scenario.linear_critical_speed:
        out["critical_speed_kmh"] = critical_speed(vehicle, 5.0, 600.0) * KMH
    return out


def linear_critical_speed_response(
    parameters: Mapping[str, float], context: Any
) -> dict[str, float]:
    """Cheap response for large N: linear critical speed (km/h) of the sampled vehicle and
    the 'linearly unstable at the operating speed' indicator. ``context`` = (vehicle,
    operating speed km/h[, fixed overrides])."""

    vehicle, speed_kmh, *rest = context
    overrides = dict(rest[0]) if rest else {}
    overrides.update(parameters)
    vc = critical_speed(load_vehicle(vehicle, overrides), 5.0, 600.0) * KMH
    if math.isnan(vc):
        vc = 600.0 * KMH  # stable over the whole search range: censored at its top
    return {"critical_speed_kmh": vc, "linearly_unstable": float(vc <= speed_kmh)}


def _time_domain_response(parameters, scenario):
    return run_time_domain(parameters, scenario)


def _time_domain_response_many(parameter_sets, scenario):
    return run_time_domain_many(parameter_sets, scenario)


def default_parameters(vehicle: str = "high_speed_train") -> dict[str, float]:
    """Nominal values of every non-zero suspension stiffness and damping of a vehicle."""

    v = load_vehicle(vehicle)
    return {k: v.get(k) for k in suspension_keys(v)}


def run_reliability(
    scenario: Scenario,
    n: int,
    *,
    keys: Sequence[str] | None = None,
    rel_std: float = DEFAULT_REL_STD,
    seed: int = 0,
    response: str = "time",
    scheduler=None,
    max_workers: int | None = None,
    progress: bool = False,
) -> MonteCarloResult:
    """Monte Carlo of ``scenario`` over the suspension parameters (``response="time"``:
    time-domain indices; ``"linear"``: linear critical speed only, for large N)."""
    nominal = default_parameters(scenario.vehicle)
    if keys is not None:
        nominal = {k: nominal[k] for k in keys}
    fn_many = None
    if response == "time":
        fn, fn_many, ctx = _time_domain_response, _time_domain_response_many, scenario
    elif response == "linear":
        fn = linear_critical_speed_response
        ctx = (scenario.vehicle, scenario.speed_kmh, dict(scenario.overrides))
    else:
        raise ValueError(f"response must be 'time' or 'linear', got {response!r}")
    res = monte_carlo(
        fn,
        nominal,
        n,
        context=ctx,
        rel_std=rel_std,
        seed=seed,
        scheduler=scheduler,
        max_workers=max_workers,
        progress=progress,
        fn_many=fn_many,
    )
    res.settings = {"scenario": scenario.as_dict(), "response": response}
    return res


# ---------------------------------------------------------------------- plots


def plot_distributions(res: MonteCarloResult, path, limits=None) -> None:
    """Histogram of every metric with its limit line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    limits = LIMITS if limits is None else limits
    names = [m for m in res.metrics() if np.isfinite(res.metric(m)).any()]
    cols = min(3, max(1, len(names)))
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 3.6 * rows), squeeze=False)
    for ax, name in zip(axes.flat, names, strict=False):
        v = res.metric(name)
        v = v[np.isfinite(v)]
        ax.hist(
            v,
            bins=min(40, max(5, int(math.sqrt(v.size)))),
            color="tab:blue",
            alpha=0.8,
            label=f"N = {v.size}",
        )
        if name in limits:
            ax.axvline(
                limits[name][0], color="tab:red", ls="--", label=f"limit {limits[name][0]:g}"
            )
        ax.set_xlabel(METRIC_LABELS.get(name, name))
        ax.set_ylabel("runs")
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(names) :]:
        ax.set_visible(False)
    fig.suptitle(f"Monte Carlo distributions ({res.rel_std:.0%} std, seed {res.seed})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_convergence(res: MonteCarloResult, path, limits=None) -> None:
    """Running exceedance probability with its Wilson 95 % band, and running means, vs N."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    limits = LIMITS if limits is None else limits
    names = [m for m in limits if m in res.metrics() and np.isfinite(res.metric(m)).any()]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(13, 4.8))
    for name in names:
        c = convergence(res.metric(name), limits[name][0])
        (line,) = a1.semilogx(c["n"], c["p"], label=f"P({name} > {limits[name][0]:g})")
        a1.fill_between(c["n"], c["ci_low"], c["ci_high"], color=line.get_color(), alpha=0.2)
    a1.set_xlabel("number of runs N")
    a1.set_ylabel("exceedance probability (-), Wilson 95 % band")
    a1.set_title("Exceedance probability versus N")
    a1.grid(True, which="both", alpha=0.3)
    if names:
        a1.legend(fontsize=8)
    for name in res.metrics():
        v = res.metric(name)
        if name == "hunting_alarm" or not np.isfinite(v).any():
            continue
        c = convergence(v, math.inf)
        ref = c["mean"][-1] if c["mean"][-1] else 1.0
        a2.semilogx(c["n"], c["mean"] / ref, label=name)
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    for ax in (a1, a2):
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
    a2.set_xlabel("number of runs N")
    a2.set_ylabel("running mean / final mean (-)")
    a2.set_title("Running mean of each metric versus N")
    a2.grid(True, which="both", alpha=0.3)
    a2.legend(fontsize=8)
    fig.suptitle(f"Monte Carlo convergence ({res.n} runs, seed {res.seed})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report_markdown(
    res: MonteCarloResult,
    limits=None,
    plots: dict[str, str] | None = None,
    confidence: float = 0.95,
) -> str:
    """Markdown report: settings, per-metric statistics, exceedances with Wilson CIs."""

    limits = LIMITS if limits is None else limits
    lines = ["# Monte Carlo uncertainty and reliability (seed 003)", ""]
    sc = res.settings.get("scenario", {})
    if sc:
        lines.append("Scenario: " + ", ".join(f"{k} = {v}" for k, v in sc.items()))
    lines.append(
        f"N = {res.n} runs, parameters ~ truncated normal, std {res.rel_std:.0%} of "
        f"nominal, bounds [0, ∞), seed {res.seed}; executor {res.executor}; wall "
        f"time {res.wall_time_s:.1f} s; response {res.settings.get('response', '?')}."
    )
    lines += [
        "",
        "Sampled parameters: "
        + ", ".join(f"{short_name(k)} = {v:.4g}" for k, v in res.nominal.items()),
        "",
        "## Distributions",
        "",
        "| metric | N | mean | std | p05 | median | p95 | max |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for m in res.metrics():
        s = res.summary(m)
        if not s.get("n"):
            lines.append(f"| {m} | 0 | – | – | – | – | – | – |")
            continue
        lines.append(
            f"| {METRIC_LABELS.get(m, m)} | {s['n']} | {s['mean']:.4g} | "
            f"{s['std']:.3g} | {s['p05']:.4g} | {s['median']:.4g} | {s['p95']:.4g} "
            f"| {s['max']:.4g} |"
        )
    lines += [
        "",
        f"## Exceedance probabilities ({confidence:.0%} Wilson score interval)",
        "",
        "| metric | limit | exceedances | N | P | CI low | CI high | Clopper–Pearson |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for e in res.exceedances(limits, confidence):
        if e.n == 0:
            continue
        cp = clopper_pearson_interval(e.count, e.n, confidence)
        lines.append(
            f"| {e.metric} | > {e.limit:g} | {e.count} | {e.n} | {e.probability:.4f} "
            f"| {e.ci_low:.4f} | {e.ci_high:.4f} | [{cp[0]:.4f}, {cp[1]:.4f}] |"
        )
    if plots:
        lines += ["", "## Plots", ""]
        for title, p in plots.items():
            lines += [f"![{title}]({p})", ""]
    return "\n".join(lines)
