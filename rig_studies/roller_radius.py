"""Rig versus track linear critical speed as a function of the roller radius R.

Regenerates ``docs/figures/roller_radius_critical_speed.png`` and prints the table of
docs/physics.md §3.2::

    ./rig run python -m rig_studies.roller_radius            # figure + table
    ./rig run python -m rig_studies.roller_radius --no-plot  # table only

The roller radius and the nominal contact angle are passed as overrides
(``vehicle.with_overrides``); the vehicle YAMLs are not touched. Rig terms (longitudinal
creepage conicity lambda_e + (r0/R)(lambda_e - t b/(b - t r0)), t = tan delta0, gravitational yaw
stiffness
-W (b - t r0)(b + t R)/(R + r0)): docs/physics.md §3.1 (derivation; no published form was
reachable). Critical speed: root of the least damping ratio (seed 000 Eq. 2.20–2.21).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

from rig_sim.core.stability import critical_speeds
from rig_sim.core.vehicle import build_model, load_vehicle

KMH = 3.6
VEHICLES = ("sun2013_15dof", "high_speed_train")
RADII_M = (0.5, 0.6, 0.685, 0.8, 1.0, 1.25, 1.5, 2.0, 3.0, 4.0, 5.0, 7.0, 10.0)
R_DEMO_M = 0.685  # assumed roller radius of the demo rig (high_speed_train.yaml)
DEFAULT_FIGURE = Path(__file__).resolve().parents[1] / "docs" / "figures"
FIGURE_NAME = "roller_radius_critical_speed.png"


@dataclass(frozen=True)
class Case:
    """One contact-angle assumption: label and delta0 (rad) as a function of conicity."""

    label: str
    key: str

    def delta0(self, conicity: float, default: float, b: float, r0: float) -> float:
        if self.key == "conformal":
            return 0.0  # tan(delta0) << lambda_e: the textbook lambda (1 + r0/R)
        if self.key == "fixed":
            # contact point fixed on the roller (lambda_R = 0): lambda_e = t b/(b - t r0);
            # pure cones on crowned rollers come close (lambda_R = O(t² rho_r / b))
            return math.atan(conicity * b / (b + conicity * r0))
        return default


CASES = (
    Case("tan δ0 = 0: λ(1 + r0/R), previous creepage form", "conformal"),
    Case("δ0 = 0.025 rad (default, 1:40 assumed)", "default"),
    Case("contact fixed on the roller (λ_R = 0, ≈ pure cones)", "fixed"),
)


def critical_speed_kmh(name: str, overrides: dict[str, float], v_max_kmh: float) -> float:
    """Overall linear critical speed (km/h) of vehicle ``name`` with overrides; nan if none."""
    v = load_vehicle(name).with_overrides(overrides)
    res = critical_speeds(build_model(v), 5.0, v_max_kmh / KMH, n_grid=120)
    return math.nan if res.overall_mps is None else res.overall_mps * KMH


def study(name: str, radii=RADII_M, v_max_kmh: float = 1500.0) -> dict[str, object]:
    """Track critical speed and, per contact-angle case, the rig critical speed per radius."""
    v = load_vehicle(name)
    lam = v.get("contact.conicity")
    d_default = v.get("contact.nominal_contact_angle_rad")
    b, r0 = v.get("wheelset.semi_contact_distance_m"), v.get("wheelset.rolling_radius_m")
    track = critical_speed_kmh(name, {"contact.roller_radius_m": math.inf}, v_max_kmh)
    rig: dict[str, list[float]] = {}
    for case in CASES:
        d0 = case.delta0(lam, d_default, b, r0)
        rig[case.label] = [
            critical_speed_kmh(
                name,
                {"contact.roller_radius_m": R, "contact.nominal_contact_angle_rad": d0},
                v_max_kmh,
            )
            for R in radii
        ]
    return {"name": name, "conicity": lam, "track": track, "radii": list(radii), "rig": rig}


def plot(results: list[dict[str, object]], out_dir: Path) -> Path:
    """Write the figure (one panel per vehicle, log R axis, track as a line)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(6.0 * len(results), 4.4))
    if len(results) == 1:
        axes = [axes]
    styles = ("s--", "o-", "^:")
    for ax, res in zip(axes, results, strict=True):
        radii = res["radii"]
        for (label, vals), st in zip(res["rig"].items(), styles, strict=True):
            ax.plot(radii, vals, st, ms=4, label=f"rig, {label}")
        ax.axhline(res["track"], color="k", lw=1.2, label=f"track (R = ∞): {res['track']:.0f}")
        ax.axvline(R_DEMO_M, color="0.6", lw=0.8, ls="--")
        ax.text(
            R_DEMO_M * 1.03,
            0.72,
            "R = 0.685 m\n(demo rig)",
            transform=ax.get_xaxis_transform(),
            fontsize=8,
            color="0.3",
        )
        ax.set_xscale("log")
        ax.set_xlabel("roller radius R (m)")
        ax.set_ylabel("linear critical speed (km/h)")
        ax.set_title(f"{res['name']} (λ = {res['conicity']:g})")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7.5, loc="lower right")
    fig.suptitle("Roller rig versus tangent track: linear critical speed (docs/physics.md §3)")
    fig.tight_layout()
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / FIGURE_NAME
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def table(results: list[dict[str, object]]) -> str:
    """Markdown table: track, and the rig at the demo radius per case, with the ratio."""
    lines = ["| vehicle | track | " + " | ".join(c.label for c in CASES) + " |"]
    lines.append("|---" * (2 + len(CASES)) + "|")
    for res in results:
        i = res["radii"].index(R_DEMO_M)
        cells = []
        for c in CASES:
            vc = res["rig"][c.label][i]
            cells.append(f"{vc:.1f} ({vc / res['track']:.3f})")
        lines.append(f"| {res['name']} | {res['track']:.1f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", type=Path, default=DEFAULT_FIGURE)
    ap.add_argument("--no-plot", action="store_true")
    args = ap.parse_args(argv)
    results = [study(n) for n in VEHICLES]
    print(f"linear critical speed (km/h) at R = {R_DEMO_M} m, ratio to track in brackets")
    print(table(results))
    for res in results:
        print(res["name"], "rig (default δ0) per R:")
        default_label = CASES[1].label
        for R, vc in zip(res["radii"], res["rig"][default_label], strict=True):
            print(f"  R = {R:6.3f} m: {vc:7.1f} km/h  ({vc / res['track']:.3f} of track)")
    if not args.no_plot:
        print("figure:", plot(results, args.out_dir))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
