"""``rigctl damper-loops`` and ``rigctl yaw-damper-test``: damper characterisation tools.

* ``damper-loops``: harmonic test of an MR damper set at one or more constant commands;
  prints peak force, energy per cycle and equivalent viscous damping, and optionally draws
  the force-displacement and force-velocity loops (seed 000 Fig. 18).
* ``yaw-damper-test``: harmonic test of a Maxwell yaw damper over a frequency range; prints
  and plots the dynamic stiffness and damping (seed 002 Eq. 11-12, Fig. 5) and R_K.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np


def _floats(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}"
        ) from None
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return values


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return v


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``damper-loops`` and ``yaw-damper-test`` to a ``rigctl`` subparsers object."""
    p = subparsers.add_parser(
        "damper-loops",
        help="MR damper hysteresis loops at constant current (seed 000 Fig. 18)",
        description=(
            "Drive an MR damper set with x = X sin(2 pi f t) at constant command(s) and "
            "report peak force, energy dissipated per cycle and equivalent viscous damping "
            "of the last of three cycles. Commands are in A (in V for spencer1997)."
        ),
    )
    p.add_argument("--damper", default="railway_secondary_lateral", help="set name or YAML path")
    p.add_argument("--amplitude", type=_positive, default=0.015, help="stroke amplitude X (m)")
    p.add_argument("--frequency", type=_positive, default=1.0, help="frequency f (Hz)")
    p.add_argument(
        "--current",
        type=_floats,
        default=[0.0, 0.5, 1.0, 1.5],
        help="comma-separated constant commands, e.g. 0,0.5,1,1.5 (A; V for spencer1997)",
    )
    p.add_argument("--substeps", type=int, default=None, help="integration sub-steps per 1 ms")
    p.add_argument("--plot", metavar="FILE.png", help="write the loops to this PNG")
    p.set_defaults(func=cmd_damper_loops)

    q = subparsers.add_parser(
        "yaw-damper-test",
        help="yaw damper dynamic stiffness and damping vs frequency (seed 002 Fig. 5)",
        description=(
            "Harmonic test of a Maxwell yaw damper (5 cycles, last one used, seed 002 §3.1); "
            "dynamic stiffness and damping by seed 002 Eq. 11-12 and R_K = K(10 Hz)/K(1 Hz)."
        ),
    )
    q.add_argument(
        "--damper",
        action="append",
        help="yaw damper set name or YAML path; repeat to compare (default: both shipped sets)",
    )
    q.add_argument(
        "--amplitude",
        type=_floats,
        default=[0.001, 0.002],
        help="comma-separated amplitudes d0 (m), default 0.001,0.002 (seed 002)",
    )
    q.add_argument(
        "--frequencies",
        type=_floats,
        default=[float(f) for f in range(1, 11)],
        help="comma-separated frequencies (Hz), default 1..10 (seed 002)",
    )
    q.add_argument("--plot", metavar="FILE.png", help="write K and C vs frequency to this PNG")
    q.set_defaults(func=cmd_yaw_damper_test)


def cmd_damper_loops(args: argparse.Namespace) -> int:
    """Handler of ``rigctl damper-loops``."""
    from damper_ctrl.core.mr_damper import harmonic_loops, load_damper

    try:
        params = load_damper(args.damper)
        levels = np.asarray(args.current, dtype=float)
        if np.any(levels < 0) or np.any(levels > params.max_current_a):
            raise ValueError(
                f"--current {args.current}: must lie in [0, {params.max_current_a}] "
                f"{params.command_unit} for {params.name}"
            )
        loops = harmonic_loops(
            params, args.amplitude, args.frequency, levels, substeps=args.substeps
        )
    except (ValueError, FileNotFoundError) as error:
        print(f"rigctl damper-loops: {error}", file=sys.stderr)
        return 2
    unit = params.command_unit
    w = 2 * math.pi * args.frequency
    v_peak = args.amplitude * w
    print(
        f"damper {params.name} ({params.model}), X = {args.amplitude * 1e3:.2f} mm, "
        f"f = {args.frequency:g} Hz, peak stroke rate {v_peak:.4f} m/s"
    )
    print(
        f"{'command (' + unit + ')':>12} {'peak |F| (N)':>14} "
        f"{'E/cycle (J)':>12} {'c_eq (N s/m)':>14}"
    )
    c_eq = loops.energy_per_cycle_j / (math.pi * w * args.amplitude**2)
    for lvl, fp, e, c in zip(
        loops.currents, loops.peak_force_n, loops.energy_per_cycle_j, c_eq, strict=True
    ):
        print(f"{lvl:12.3f} {fp:14.1f} {e:12.3f} {c:14.0f}")
    if args.plot:
        _plot_loops(loops, params, args.plot)
        print(f"wrote {args.plot}")
    return 0


def _plot_loops(loops, params, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    unit = params.command_unit
    for lvl, force in zip(loops.currents, loops.force_n, strict=True):
        label = f"{lvl:g} {unit}"
        ax1.plot(loops.stroke_m * 1e3, force / 1e3, label=label)
        ax2.plot(loops.stroke_rate_m_s, force / 1e3, label=label)
    ax1.set_xlabel("stroke (mm)")
    ax1.set_ylabel("damper force (kN)")
    ax1.set_title("force-displacement")
    ax2.set_xlabel("stroke rate (m/s)")
    ax2.set_ylabel("damper force (kN)")
    ax2.set_title("force-velocity")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend(title="command")
    fig.suptitle(
        f"{params.name}: X = {loops.amplitude_m * 1e3:g} mm, f = {loops.frequency_hz:g} Hz "
        "(cf. seed 000 Fig. 18)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def cmd_yaw_damper_test(args: argparse.Namespace) -> int:
    """Handler of ``rigctl yaw-damper-test``."""
    from damper_ctrl.core.yaw_damper import dynamic_characteristics, load_yaw_damper

    names = args.damper or ["yaw_maxwell_reference", "yaw_fss"]
    try:
        sets = [load_yaw_damper(n) for n in names]
        freqs = np.asarray(args.frequencies, dtype=float)
        if np.any(freqs <= 0) or any(a <= 0 for a in args.amplitude):
            raise ValueError("frequencies and amplitudes must be > 0")
    except (ValueError, FileNotFoundError) as error:
        print(f"rigctl yaw-damper-test: {error}", file=sys.stderr)
        return 2
    results = []
    for p in sets:
        for d0 in args.amplitude:
            r = dynamic_characteristics(p, d0, freqs)
            results.append((p, r))
            has_rk = freqs.min() <= 1.0 and freqs.max() >= 10.0
            rk = f"R_K = K(10 Hz)/K(1 Hz) = {r.ratio():.2f}" if has_rk else "R_K n/a (need 1-10 Hz)"
            print(f"{p.name}, d0 = {d0 * 1e3:g} mm: {rk}")
            print(f"  {'f (Hz)':>8} {'K (MN/m)':>10} {'C (kN s/m)':>11} {'phi (deg)':>10}")
            for f, k, c, ph in zip(
                r.frequency_hz, r.stiffness_n_per_m, r.damping_ns_per_m, r.phase_rad, strict=True
            ):
                print(f"  {f:8.2f} {k / 1e6:10.3f} {c / 1e3:11.1f} {math.degrees(ph):10.1f}")
    if args.plot:
        _plot_yaw(results, args.plot)
        print(f"wrote {args.plot}")
    return 0


def _plot_yaw(results, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    for p, r in results:
        label = f"{p.name}, {r.amplitude_m * 1e3:g} mm"
        ax1.plot(r.frequency_hz, r.stiffness_n_per_m / 1e6, "o-", label=label)
        ax2.plot(r.frequency_hz, r.damping_ns_per_m / 1e3, "o-", label=label)
    ax1.set_xlabel("frequency (Hz)")
    ax1.set_ylabel("dynamic stiffness K (MN/m)")
    ax1.set_title("dynamic stiffness (seed 002 Eq. 11)")
    ax2.set_xlabel("frequency (Hz)")
    ax2.set_ylabel("dynamic damping C (kN s/m)")
    ax2.set_title("dynamic damping (seed 002 Eq. 12)")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.suptitle("Yaw damper harmonic test (cf. seed 002 Fig. 5)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
