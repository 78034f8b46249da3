"""``rigctl`` linear-stability subcommands: critical-speed, modes, sweep, damping-plot.

Speeds on the command line are in km/h (the API works in m/s). Parameters are the dotted
keys of the vehicle YAML (``rigctl critical-speed --vehicle NAME --list-params``).
Sources: seed 000 §2–5 (damping ratio Eq. 2.21, Figs 2–5 damping ratio vs speed,
Figs 6–14 critical speed vs suspension parameters, Eq. 5.1 sensitivity).
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np

from rig_cli.common import add_vehicle_arguments, guard, parse_overrides

KMH = 3.6


def register(subparsers: Any) -> None:
    """Add critical-speed, modes, sweep and damping-plot to an argparse subparsers object."""
    p = subparsers.add_parser(
        "critical-speed",
        help="linear critical speed, overall and per mode (speeds in km/h)",
        description="Linear critical speed by root finding on the least damping ratio "
        "(seed 000 §2-4). Speeds in km/h.",
    )
    _common(p)
    _speed_range(p)
    p.add_argument(
        "--sensitivity",
        metavar="KEY",
        action="append",
        default=[],
        help="also print S = (dVc/Vc)/(dx/x) for this parameter (seed 000 Eq. 5.1)",
    )
    p.add_argument(
        "--list-params", action="store_true", help="list the numeric parameter keys and exit"
    )
    p.set_defaults(func=_critical_speed)

    p = subparsers.add_parser(
        "modes",
        help="eigenmodes at one speed: frequency (Hz), damping ratio, label",
        description="Eigenmodes of the linear model at one roller speed (km/h).",
    )
    _common(p)
    p.add_argument("--speed", type=float, required=True, metavar="KMH", help="roller speed in km/h")
    p.add_argument("--all", action="store_true", help="include non-oscillatory (real) eigenvalues")
    p.set_defaults(func=_modes)

    p = subparsers.add_parser(
        "sweep",
        help="critical speed versus a parameter (seed 000 Figs 6-14)",
        description="Overall (and with --per-mode, per-mode) linear critical speed versus one "
        "vehicle parameter. --from/--to are parameter values in the key's units; critical "
        "speeds are reported in km/h.",
    )
    _common(p)
    p.add_argument("--param", required=True, metavar="KEY", help="dotted parameter key")
    p.add_argument("--from", dest="x_from", type=float, required=True, help="first parameter value")
    p.add_argument("--to", dest="x_to", type=float, required=True, help="last parameter value")
    p.add_argument("--points", type=int, default=15, help="number of parameter values (default 15)")
    p.add_argument(
        "--spacing",
        choices=("auto", "log", "linear"),
        default="auto",
        help="value spacing; auto = log when to/from >= 10",
    )
    p.add_argument("--per-mode", action="store_true", help="also compute per-mode critical speeds")
    p.add_argument("--plot", metavar="FILE.png", help="write a plot")
    _speed_range(p)
    p.set_defaults(func=_sweep)

    p = subparsers.add_parser(
        "damping-plot",
        help="damping ratio of every mode versus speed (seed 000 Figs 2-5)",
        description="Damping ratio (-sigma/|lambda|) of each tracked mode versus roller speed "
        "(km/h), seed 000 Figs 2-5.",
    )
    _common(p, json_flag=True)
    p.add_argument(
        "--from", dest="v_from", type=float, required=True, metavar="KMH", help="first speed, km/h"
    )
    p.add_argument(
        "--to", dest="v_to", type=float, required=True, metavar="KMH", help="last speed, km/h"
    )
    p.add_argument("--points", type=int, default=80, help="number of speeds (default 80)")
    p.add_argument("--plot", metavar="FILE.png", required=True, help="output image")
    p.add_argument(
        "--max-modes", type=int, default=12, help="plot only the N least-damped modes (default 12)"
    )
    p.set_defaults(func=_damping_plot)


def _common(p: argparse.ArgumentParser, json_flag: bool = True) -> None:
    add_vehicle_arguments(
        p, "override a parameter (repeatable), e.g. secondary.lateral_damping_ns_per_m=3e4"
    )
    p.add_argument(
        "--mr-equivalent-damping",
        type=float,
        default=None,
        metavar="NS_PER_M",
        help="replace the passive secondary lateral dampers by MR dampers with this "
        "equivalent viscous damping per damper (N·s/m)",
    )
    if json_flag:
        p.add_argument("--json", action="store_true", help="machine-readable output")


def _speed_range(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--speed-min",
        type=float,
        default=18.0,
        metavar="KMH",
        help="search from (km/h, default 18)",
    )
    p.add_argument(
        "--speed-max",
        type=float,
        default=900.0,
        metavar="KMH",
        help="search to (km/h, default 900)",
    )


def _load(args: argparse.Namespace):
    from rig_sim.core.vehicle import load_vehicle

    return load_vehicle(args.vehicle, parse_overrides(args.overrides))


def _build_kw(args: argparse.Namespace) -> dict[str, Any]:
    return (
        {}
        if args.mr_equivalent_damping is None
        else {"mr_equivalent_damping_ns_per_m": args.mr_equivalent_damping}
    )


def _fmt_kmh(v: float | None) -> str:
    return "stable in range" if v is None or not math.isfinite(v) else f"{v * KMH:8.1f} km/h"


@guard
def _critical_speed(args: argparse.Namespace) -> int:
    """Print overall and per-mode critical speeds."""
    from rig_sim.core.stability import critical_speeds, sensitivity
    from rig_sim.core.vehicle import build_model, parameter_keys

    vehicle = _load(args)
    if args.list_params:
        for k in parameter_keys(vehicle):
            print(f"{k} = {vehicle.get(k):g}")
        return 0
    vmin, vmax = args.speed_min / KMH, args.speed_max / KMH
    _check_range(vmin, vmax)
    res = critical_speeds(build_model(vehicle, **_build_kw(args)), vmin, vmax)
    sens = {
        k: sensitivity(vehicle, k, 0.05, vmin, vmax, **_build_kw(args)) for k in args.sensitivity
    }
    if args.json:
        out = res.as_dict()
        out["vehicle"] = vehicle.name
        out["sensitivity"] = sens
        print(json.dumps(out, indent=2))
        return 0
    print(
        f"vehicle {vehicle.name}: linear critical speed {_fmt_kmh(res.overall_mps)}"
        + (
            f", limited by {res.limiting_mode} ({res.limiting_frequency_hz:.2f} Hz)"
            if res.limiting_mode
            else ""
        )
    )
    print(f"searched {args.speed_min:g}-{args.speed_max:g} km/h; per mode (damping ratio zero):")
    for name, v in res.per_mode.items():
        print(f"  {v * KMH:8.1f} km/h  {name}")
    if not res.per_mode:
        print("  (no mode becomes unstable in the range)")
    for k, s in sens.items():
        print(f"sensitivity S[{k}] = {s:+.4f}")
    return 0


def _check_range(vmin: float, vmax: float) -> None:
    if not (math.isfinite(vmin) and math.isfinite(vmax) and 0 < vmin < vmax):
        raise ValueError(
            f"speed range must satisfy 0 < min < max, got {vmin * KMH:g}-{vmax * KMH:g} km/h"
        )


@guard
def _modes(args: argparse.Namespace) -> int:
    """Print the eigenmodes at one speed."""
    from rig_sim.core.stability import modes
    from rig_sim.core.vehicle import build_model

    vehicle = _load(args)
    if not (math.isfinite(args.speed) and args.speed > 0):
        raise ValueError(f"--speed must be > 0 km/h, got {args.speed}")
    ms = modes(build_model(vehicle, **_build_kw(args)), args.speed / KMH)
    if not args.all:
        ms = [m for m in ms if m.oscillatory]
    if args.json:
        print(
            json.dumps(
                [
                    {
                        "label": m.label,
                        "description": m.description,
                        "frequency_hz": m.frequency_hz,
                        "damping_ratio": m.damping_ratio,
                        "eigenvalue": [m.eigenvalue.real, m.eigenvalue.imag],
                        "participation": m.participation,
                    }
                    for m in ms
                ],
                indent=2,
            )
        )
        return 0
    print(f"vehicle {vehicle.name} at {args.speed:g} km/h ({args.speed / KMH:.2f} m/s)")
    print(f"{'freq Hz':>9} {'damping':>9}  mode (dominant DOFs by kinetic-energy participation)")
    for m in ms:
        print(f"{m.frequency_hz:9.3f} {m.damping_ratio:9.4f}  {m.description}")
    return 0


@guard
def _sweep(args: argparse.Namespace) -> int:
    """Critical speed versus one parameter, optional plot."""
    from rig_sim.core.stability import sweep, sweep_per_mode

    vehicle = _load(args)
    vehicle.get(args.param)  # KeyError names the known keys
    if args.points < 2:
        raise ValueError("--points must be >= 2")
    lo, hi = args.x_from, args.x_to
    log = args.spacing == "log" or (args.spacing == "auto" and lo > 0 and hi / lo >= 10)
    if log and not (lo > 0 and hi > 0):
        raise ValueError("log spacing needs positive --from/--to")
    values = np.geomspace(lo, hi, args.points) if log else np.linspace(lo, hi, args.points)
    vmin, vmax = args.speed_min / KMH, args.speed_max / KMH
    _check_range(vmin, vmax)
    kw = _build_kw(args)
    overall = sweep(vehicle, args.param, values, vmin, vmax, **kw)
    per_mode: dict[str, list[float]] = {}
    if args.per_mode:
        results = sweep_per_mode(vehicle, args.param, values, vmin, vmax, **kw)
        names = sorted({n for r in results for n in r.per_mode})
        per_mode = {n: [r.per_mode.get(n, math.nan) for r in results] for n in names}
    if args.json:
        print(
            json.dumps(
                {
                    "vehicle": vehicle.name,
                    "param": args.param,
                    "values": values.tolist(),
                    "critical_speed_kmh": [
                        None if not math.isfinite(v) else v * KMH for v in overall
                    ],
                    "per_mode_kmh": {
                        n: [None if not math.isfinite(v) else v * KMH for v in vs]
                        for n, vs in per_mode.items()
                    },
                },
                indent=2,
            )
        )
    else:
        print(f"vehicle {vehicle.name}: critical speed versus {args.param}")
        for x, v in zip(values, overall, strict=True):
            print(f"  {x:12.5g}  {_fmt_kmh(v)}")
    if args.plot:
        _plot_sweep(
            args.plot,
            vehicle.name,
            args.param,
            values,
            overall,
            per_mode,
            log,
            (args.speed_min, args.speed_max),
        )
    return 0


def _plot_sweep(path, name, param, values, overall, per_mode, log, speed_range) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(11, 5.5))
    for mode, vs in per_mode.items():
        ax.plot(values, np.asarray(vs) * KMH, "-o", lw=1, ms=4, alpha=0.75, label=mode)
    ax.plot(
        values, np.asarray(overall) * KMH, "k-o", lw=2.2, ms=3, label="vehicle (least damped mode)"
    )
    if log:
        ax.set_xscale("log")
    ax.set_xlabel(_axis_label(param))
    ax.set_ylabel("linear critical speed (km/h)")
    finite = [v * KMH for v in overall if math.isfinite(v)]
    for vs in per_mode.values():
        finite += [v * KMH for v in vs if math.isfinite(v)]
    top = min(speed_range[1], 1.15 * max(finite)) if finite else speed_range[1]
    ax.set_ylim(0.0, top)
    ax.set_title(f"{name}: critical speed vs {param}\n(cf. seed 000 Figs 6-11)", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="mode")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _axis_label(key: str) -> str:
    units = {
        "_ns_per_m": "N·s/m",
        "_n_per_m": "N/m",
        "_nm_per_rad": "N·m/rad",
        "_kgm2": "kg·m²",
        "_kg": "kg",
        "_m": "m",
        "_n": "N",
        "_nm": "N·m",
    }
    for suffix, unit in units.items():
        if key.endswith(suffix):
            return f"{key} ({unit})"
    return f"{key} (-)"


@guard
def _damping_plot(args: argparse.Namespace) -> int:
    """Damping ratio of the tracked modes versus speed (seed 000 Figs 2-5)."""
    from rig_sim.core.stability import track_modes
    from rig_sim.core.vehicle import build_model

    vehicle = _load(args)
    vmin, vmax = args.v_from / KMH, args.v_to / KMH
    _check_range(vmin, vmax)
    if args.points < 2:
        raise ValueError("--points must be >= 2")
    speeds = np.linspace(vmin, vmax, args.points)
    tracks = track_modes(build_model(vehicle, **_build_kw(args)), speeds, oscillatory_only=True)
    zeta = tracks.damping_ratios
    order = np.argsort(zeta.min(axis=0))[: args.max_modes]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(11, 5.5))
    for j in order:
        f = np.median(tracks.frequencies_hz[:, j])
        ax.plot(speeds * KMH, zeta[:, j], lw=1.3, label=f"{tracks.names[j]} (~{f:.1f} Hz)")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("roller speed (km/h)")
    ax.set_ylabel("damping ratio -σ/|λ| (-)")
    ax.set_title(f"{vehicle.name}: damping ratio versus speed (cf. seed 000 Figs 2-5)", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="mode")
    fig.tight_layout()
    fig.savefig(args.plot, dpi=120)
    plt.close(fig)
    if args.json:
        print(
            json.dumps(
                {
                    "speeds_kmh": (speeds * KMH).tolist(),
                    "modes": {tracks.names[j]: zeta[:, j].tolist() for j in order},
                },
                indent=2,
            )
        )
    else:
        print(f"wrote {args.plot} ({len(order)} least-damped of {zeta.shape[1]} modes)")
    return 0
