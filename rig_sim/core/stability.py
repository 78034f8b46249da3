"""Linear stability: eigenvalues vs speed, damping ratios, mode labels and tracking,
critical speeds by root finding, sensitivity (seed 000 Eq. 5.1) and parameter sweeps.

Damping ratio of an eigenvalue sigma ± j·omega: zeta = -sigma/sqrt(sigma² + omega²)
(seed 000 Eq. 2.20–2.21). A mode is labelled by the DOF with the largest share of its
kinetic-energy participation p_i = M_ii |phi_i|² / sum_j M_jj |phi_j|².
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq, linear_sum_assignment

from rig_sim.core.model import LateralModel, eigen
from rig_sim.core.vehicle import Vehicle, build_model

_REAL_TOL = 1e-9


@dataclass(frozen=True)
class Mode:
    """One eigenvalue (upper half-plane representative) of A(V) with its labels."""

    eigenvalue: complex
    frequency_hz: float
    damping_ratio: float
    label: str  # dominant DOF label, e.g. "rear bogie frame yaw"
    participation: dict[str, float]  # DOF label -> kinetic-energy share (sums to 1)
    vector: np.ndarray = field(repr=False)  # displacement part of the eigenvector
    oscillatory: bool = True

    @property
    def description(self) -> str:
        """Label plus the second DOF when it holds more than 25 % ('… lateral + … yaw')."""
        items = sorted(self.participation.items(), key=lambda kv: -kv[1])
        if len(items) > 1 and items[1][1] > 0.25:
            return f"{items[0][0]} + {items[1][0]}"
        return items[0][0]


def damping_ratio(eigenvalues: np.ndarray) -> np.ndarray:
    """zeta = -Re(lambda)/|lambda| (seed 000 Eq. 2.21); 1 for lambda = 0 guard."""
    lam = np.asarray(eigenvalues)
    mag = np.abs(lam)
    return np.where(mag > 0, -lam.real / np.where(mag > 0, mag, 1.0), 1.0)


def _raw_modes(model: LateralModel, speed_mps: float):
    A = model.state_matrix(speed_mps)
    w, v = eigen(A)
    n = model.n_dof
    keep = w.imag >= -_REAL_TOL * np.maximum(np.abs(w), 1.0)
    w, v = w[keep], v[:, keep]
    phi = v[:n, :]
    mass = model.static_arrays()["mass"]
    energy = mass[:, None] * np.abs(phi) ** 2
    tot = energy.sum(axis=0)
    # internal (Maxwell) relaxation modes have no displacement: share = 0 everywhere
    part = np.where(tot > 0, energy / np.where(tot > 0, tot, 1.0), 0.0)
    # normalise displacement vectors for MAC
    nrm = np.linalg.norm(phi * np.sqrt(mass)[:, None], axis=0)
    mac_vec = phi * np.sqrt(mass)[:, None] / np.where(nrm > 0, nrm, 1.0)
    return w, part, mac_vec, phi, tot


def modes(model: LateralModel, speed_mps: float) -> list[Mode]:
    """Eigenmodes of A(V) sorted by damping ratio (least damped first)."""
    w, part, _mac, phi, tot = _raw_modes(model, speed_mps)
    zeta = damping_ratio(w)
    labels = model.dof_labels
    out = []
    for k in np.argsort(zeta):
        lam = complex(w[k])
        osc = abs(lam.imag) > _REAL_TOL * max(abs(lam), 1.0)
        if tot[k] > 0 and np.isfinite(part[:, k]).all() and part[:, k].sum() > 0.5:
            dom = int(np.argmax(part[:, k]))
            label = labels[dom]
            pdict = {labels[i]: float(part[i, k]) for i in range(len(labels)) if part[i, k] > 1e-3}
        else:
            label, pdict = "internal damper state", {"internal damper state": 1.0}
        out.append(
            Mode(
                eigenvalue=lam,
                frequency_hz=abs(lam.imag) / (2 * math.pi),
                damping_ratio=float(zeta[k]),
                label=label,
                participation=pdict,
                vector=phi[:, k].copy(),
                oscillatory=osc,
            )
        )
    return out


def least_damping_ratio(model: LateralModel, speed_mps: float) -> float:
    """min over all eigenvalues of zeta(V): its zero crossing is the overall critical speed."""
    w = np.linalg.eigvals(model.state_matrix(speed_mps))
    return float(damping_ratio(w).min())


def least_damping_ratios(model: LateralModel, speeds_mps: Sequence[float]) -> np.ndarray:
    """:func:`least_damping_ratio` at each speed, the eigenvalue problems solved in one
    stacked ``eigvals`` call (numpy loops over the stack in C: a critical-speed scan of
    60 speeds spends its time in LAPACK, not in 60 Python round trips)."""
    return damping_ratio(np.linalg.eigvals(model.state_matrices(speeds_mps))).min(axis=1)


@dataclass
class ModeTracks:
    """Eigenvalues tracked continuously over a speed grid."""

    speeds_mps: np.ndarray
    eigenvalues: np.ndarray  # (n_speeds, n_tracks) complex
    labels: list[list[str]]  # labels[i][j]: label of track j at speed i
    names: list[str]  # one name per track (label at the least-damped speed, made unique)

    @property
    def damping_ratios(self) -> np.ndarray:
        """zeta per speed and track."""
        return damping_ratio(self.eigenvalues)

    @property
    def frequencies_hz(self) -> np.ndarray:
        """|Im(lambda)|/2pi per speed and track."""
        return np.abs(self.eigenvalues.imag) / (2 * math.pi)


def _match_cost(w0, v0, w1, v1) -> np.ndarray:
    mac = np.abs(v0.conj().T @ v1) ** 2  # columns unit-normalised
    scale = np.maximum(np.abs(w0)[:, None], 1.0)
    dist = np.abs(w0[:, None] - w1[None, :]) / scale
    return (1.0 - mac) + dist


def _labels_at(model: LateralModel, w: np.ndarray, v: np.ndarray) -> list[str]:
    n = model.n_dof
    mass = model.static_arrays()["mass"]
    phi = v[:n]
    energy = mass[:, None] * np.abs(phi) ** 2
    disp = np.linalg.norm(phi, axis=0)
    internal = np.linalg.norm(v[2 * n :], axis=0) if model.n_internal else np.zeros(len(w))
    labels = model.dof_labels
    out = []
    for k in range(len(w)):
        if disp[k] == 0 or internal[k] > 10 * disp[k]:
            out.append("internal damper state")
        else:
            e = energy[:, k]
            order = np.argsort(e)[::-1]
            first, second = int(order[0]), int(order[1]) if len(order) > 1 else None
            if second is not None and e[second] > 0.25 * e.sum():
                out.append(f"{labels[first]} + {labels[second]}")
            else:
                out.append(labels[first])
    return out


def track_modes(
    model: LateralModel, speeds_mps: Sequence[float], oscillatory_only: bool = False
) -> ModeTracks:
    """Compute all eigenvalues on ``speeds_mps`` and connect them into continuous tracks.

    Every eigenvalue of A(V) is tracked (constant count), matching neighbouring speeds by
    minimising (1 - MAC) + |Δλ|/max(|λ|, 1) over the full state eigenvectors with the
    Hungarian algorithm (scipy ``linear_sum_assignment``). Conjugate mirror tracks (mean
    imaginary part < 0) are dropped; ``oscillatory_only`` also drops purely real tracks.
    """
    speeds = np.asarray(speeds_mps, dtype=float)
    prev = None
    evs, labs = [], []
    for V in speeds:
        w, v = eigen(model.state_matrix(V))
        v = v / np.linalg.norm(v, axis=0)
        lab = _labels_at(model, w, v)
        if prev is not None:
            pw, pv = prev
            r, c = linear_sum_assignment(_match_cost(pw, pv, w, v))
            order = c[np.argsort(r)]
            w, v, lab = w[order], v[:, order], [lab[i] for i in order]
        evs.append(w)
        labs.append(lab)
        prev = (w, v)
    E = np.array(evs)
    mean_imag = E.imag.mean(axis=0)
    scale = np.maximum(np.abs(E).max(axis=0), 1.0)
    keep = mean_imag >= -1e-9 * scale
    # a real track and its partner are both kept only if they are genuinely distinct
    if oscillatory_only:
        keep &= np.abs(E.imag).max(axis=0) > 1e-6 * scale
    cols = np.nonzero(keep)[0]
    E = E[:, cols]
    labs = [[row[j] for j in cols] for row in labs]
    zeta = damping_ratio(E)
    names = []
    seen: dict[str, int] = {}
    for j in range(E.shape[1]):
        i = int(np.argmin(zeta[:, j]))
        base = labs[i][j]
        seen[base] = seen.get(base, 0) + 1
        names.append(base if seen[base] == 1 else f"{base} ({seen[base]})")
    return ModeTracks(speeds, E, labs, names)


@dataclass
class CriticalSpeedResult:
    """Overall and per-mode linear critical speeds (m/s); None = stable over the range."""

    overall_mps: float | None
    limiting_mode: str | None
    per_mode: dict[str, float]  # mode name -> first zero crossing of its damping ratio
    v_min_mps: float
    v_max_mps: float
    limiting_frequency_hz: float | None = None

    def as_dict(self) -> dict:
        """JSON-friendly form (speeds also in km/h)."""

        def kmh(v):
            return None if v is None else v * 3.6

        return {
            "overall_mps": self.overall_mps,
            "overall_kmh": kmh(self.overall_mps),
            "limiting_mode": self.limiting_mode,
            "limiting_frequency_hz": self.limiting_frequency_hz,
            "per_mode_mps": dict(self.per_mode),
            "per_mode_kmh": {k: v * 3.6 for k, v in self.per_mode.items()},
            "range_mps": [self.v_min_mps, self.v_max_mps],
        }


def _refine_track_root(model, V_lo, V_hi, lam_lo, lam_hi, xtol) -> float:
    """brentq on the damping ratio of the eigenvalue that continues a track between two speeds."""

    def f(V: float) -> float:
        t = (V - V_lo) / (V_hi - V_lo)
        guess = (1 - t) * lam_lo + t * lam_hi
        w = np.linalg.eigvals(model.state_matrix(V))
        k = int(np.argmin(np.abs(w - guess)))
        return float(damping_ratio(w[k]))

    return float(brentq(f, V_lo, V_hi, xtol=xtol, rtol=1e-12))


def critical_speeds(
    model: LateralModel,
    v_min: float = 5.0,
    v_max: float = 250.0,
    n_grid: int = 60,
    xtol: float = 1e-6,
) -> CriticalSpeedResult:
    """Overall critical speed (first zero of the least damping ratio, brentq) and per mode.

    A grid of ``n_grid`` speeds (m/s) only brackets sign changes; each root is refined with
    ``scipy.optimize.brentq`` to ``xtol`` m/s. An instability window narrower than the grid
    spacing could be missed: raise ``n_grid`` for unusual vehicles.
    """
    speeds = np.linspace(v_min, v_max, n_grid)
    zmin = least_damping_ratios(model, speeds)
    overall = None
    idx = np.nonzero((zmin[:-1] > 0) & (zmin[1:] <= 0))[0]
    if zmin[0] <= 0:
        overall = float(v_min)
    elif len(idx):
        i = int(idx[0])
        overall = float(
            brentq(
                lambda V: least_damping_ratio(model, V),
                speeds[i],
                speeds[i + 1],
                xtol=xtol,
                rtol=1e-12,
            )
        )
    tracks = track_modes(model, speeds)
    zeta = tracks.damping_ratios
    per_mode: dict[str, float] = {}
    for j, name in enumerate(tracks.names):
        z = zeta[:, j]
        cross = np.nonzero((z[:-1] > 0) & (z[1:] <= 0))[0]
        if z[0] <= 0:
            per_mode[name] = float(v_min)
            continue
        if not len(cross):
            continue
        i = int(cross[0])
        try:
            per_mode[name] = _refine_track_root(
                model,
                speeds[i],
                speeds[i + 1],
                tracks.eigenvalues[i, j],
                tracks.eigenvalues[i + 1, j],
                xtol,
            )
        except ValueError:  # tracking jumped between the two speeds; keep the grid estimate
            z0, z1 = z[i], z[i + 1]
            per_mode[name] = float(speeds[i] + (speeds[i + 1] - speeds[i]) * z0 / (z0 - z1))
    limiting = None
    freq = None
    if overall is not None:
        ms = modes(model, overall)
        lim = min(ms, key=lambda m: abs(m.damping_ratio))
        freq = lim.frequency_hz
        # name of the tracked mode whose crossing is closest to the overall root
        if per_mode:
            limiting = min(per_mode, key=lambda k: abs(per_mode[k] - overall))
            if abs(per_mode[limiting] - overall) > 1e-3 * max(overall, 1.0):
                limiting = lim.label
        else:
            limiting = lim.label
    per_mode = dict(sorted(per_mode.items(), key=lambda kv: kv[1]))
    return CriticalSpeedResult(overall, limiting, per_mode, float(v_min), float(v_max), freq)


def critical_speed(vehicle: Vehicle, v_min: float = 5.0, v_max: float = 250.0, **build_kw) -> float:
    """Overall linear critical speed (m/s) of a vehicle, NaN when stable on [v_min, v_max]."""
    model = build_model(vehicle, **build_kw)
    speeds = np.linspace(v_min, v_max, 60)
    zmin = least_damping_ratios(model, speeds)
    if zmin[0] <= 0:
        return float(v_min)
    idx = np.nonzero((zmin[:-1] > 0) & (zmin[1:] <= 0))[0]
    if not len(idx):
        return float("nan")
    i = int(idx[0])
    return float(
        brentq(
            lambda V: least_damping_ratio(model, V), speeds[i], speeds[i + 1], xtol=1e-6, rtol=1e-12
        )
    )


def sensitivity(
    vehicle: Vehicle,
    key: str,
    rel_step: float = 0.05,
    v_min: float = 5.0,
    v_max: float = 250.0,
    **build_kw,
) -> float:
    """S = (ΔVc/Vc)/(Δx/x) (seed 000 Eq. 5.1), central difference with x·(1 ± rel_step)."""
    x0 = vehicle.get(key)
    if x0 == 0 or not math.isfinite(x0):
        raise ValueError(f"sensitivity needs a finite non-zero {key}, got {x0}")
    if not 0 < rel_step < 1:
        raise ValueError(f"rel_step must be in (0, 1), got {rel_step}")
    vc0 = critical_speed(vehicle, v_min, v_max, **build_kw)
    vp = critical_speed(
        vehicle.with_overrides({key: x0 * (1 + rel_step)}), v_min, v_max, **build_kw
    )
    vm = critical_speed(
        vehicle.with_overrides({key: x0 * (1 - rel_step)}), v_min, v_max, **build_kw
    )
    return float(((vp - vm) / vc0) / (2 * rel_step))


def sweep(
    vehicle: Vehicle,
    key: str,
    values: Sequence[float],
    v_min: float = 5.0,
    v_max: float = 250.0,
    **build_kw,
) -> np.ndarray:
    """Overall critical speed (m/s, NaN = stable in range) for each value of parameter ``key``."""
    return np.array(
        [
            critical_speed(vehicle.with_overrides({key: float(x)}), v_min, v_max, **build_kw)
            for x in values
        ]
    )


def sweep_per_mode(
    vehicle: Vehicle,
    key: str,
    values: Sequence[float],
    v_min: float = 5.0,
    v_max: float = 250.0,
    **build_kw,
) -> list[CriticalSpeedResult]:
    """Per-mode critical speeds for each parameter value (seed 000 Figs 6–9)."""
    return [
        critical_speeds(
            build_model(vehicle.with_overrides({key: float(x)}), **build_kw), v_min, v_max
        )
        for x in values
    ]


def routh_hurwitz_single_wheelset(
    mass_kg: float,
    yaw_inertia_kgm2: float,
    lateral_stiffness_n_per_m: float,
    yaw_stiffness_nm_per_rad: float,
    f11_n: float,
    f22_n: float,
    semi_contact_distance_m: float,
    rolling_radius_m: float,
    conicity: float,
) -> float:
    """Closed-form critical speed (m/s) of a wheelset on a fixed frame (REFERENCE.md §2).

    V_c² = A1·A3·D / (m·I·A1² + A3²·a0 − A1·A3·B); inf when the denominator is <= 0.
    """
    m, I, ky, kp = mass_kg, yaw_inertia_kgm2, lateral_stiffness_n_per_m, yaw_stiffness_nm_per_rad
    b, r0, lam = semi_contact_distance_m, rolling_radius_m, conicity
    A1 = 2 * (f22_n * kp + f11_n * b * b * ky)
    A3 = 2 * (m * f11_n * b * b + I * f22_n)
    B = m * kp + I * ky
    D = 4 * f11_n * f22_n * b * b
    a0 = ky * kp + 4 * f11_n * f22_n * b * lam / r0
    den = m * I * A1 * A1 + A3 * A3 * a0 - A1 * A3 * B
    if den <= 0:
        return math.inf
    return math.sqrt(A1 * A3 * D / den)
