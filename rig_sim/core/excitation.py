"""Roller excitation: lateral alignment and cross-level irregularity versus track distance.

Pure numpy/scipy (no rclpy). The simulator integrates the travelled distance
``s = ∫ V dt`` and queries each wheelset at ``s + x_i`` (``x_i`` its longitudinal
position ahead of the reference, so the leading wheelset meets an irregularity first:
the delay-by-position-over-speed of DESIGN.md §6). Every excitation implements

    at_distance(distance_m) -> (alignment_m, d_alignment_d_distance, cross_level_rad)

for any array shape. Sign conventions follow REP 103: alignment positive to the left
(+y); cross-level is a roll angle, positive about +x (forward), i.e. left rail higher.

Sources:
- sinusoidal input: seed 001 (0.05 m amplitude at 1 rad/s for 20 s; 8 Hz and 12 Hz
  for the Sperling runs of 60 s), there given as a function of time; here of distance,
  with ``SinusoidalExcitation.from_frequency`` converting f at speed V to λ = V/f.
- random input: the German high-speed track irregularity spectra ("low" and "high"
  interference, DB/ORE B176 family) as used in public vehicle-dynamics codes (see
  docs/excitation_and_metrics.md for the formulas and the public sources checked).
- measured input: a CSV file like the maintenance-data irregularities of seed 003 §3.5.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
from scipy.interpolate import CubicSpline

from rig_common.config_files import (
    MeasuredSpec,
    NoExcitationSpec,
    RandomTrackSpec,
    SinusoidalSpec,
    excitation_spec,
)
from rig_common.config_schema import Schema, validate_config
from rig_common.resources import config_dir

Triple = tuple[np.ndarray, np.ndarray, np.ndarray]

__all__ = [
    "Excitation",
    "NoExcitation",
    "SinusoidalExcitation",
    "RandomTrackExcitation",
    "MeasuredExcitation",
    "TrackSpectrum",
    "TRACK_SPECTRA",
    "make_excitation",
    "write_measured_csv",
    "MEASURED_COLUMNS",
]


@runtime_checkable
class Excitation(Protocol):
    """What the physics core consumes from a roller excitation."""

    def at_distance(self, distance_m: np.ndarray) -> Triple:
        """Lateral alignment (m), d(alignment)/d(distance) (m/m), cross-level (rad)."""
        ...


def _as_distance(distance_m: np.ndarray) -> np.ndarray:
    s = np.asarray(distance_m, dtype=float)
    if not np.all(np.isfinite(s)):
        bad = s[~np.isfinite(s)].ravel()[0]
        raise ValueError(f"distance_m must be finite, got {bad!r}")
    return s


def _ramp(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Raised-cosine ramp w(u) = (1 - cos(pi u))/2 on u in [0, 1], and dw/du (C1 at both ends)."""
    u = np.clip(u, 0.0, 1.0)
    w = 0.5 * (1.0 - np.cos(np.pi * u))
    dw = 0.5 * np.pi * np.sin(np.pi * u)
    return w, dw


# --------------------------------------------------------------------------- none


class NoExcitation:
    """Ideal (tangent, perfect) track: zero alignment, slope and cross-level everywhere."""

    def at_distance(self, distance_m: np.ndarray) -> Triple:
        s = _as_distance(distance_m)
        z = np.zeros_like(s)
        return z, z.copy(), z.copy()

    def __repr__(self) -> str:
        return "NoExcitation()"


# ----------------------------------------------------------------------- sinusoid


class SinusoidalExcitation:
    """y(s) = A·w(s)·sin(2π(s − s0)/λ + φ), θ(s) = Θ·w(s)·sin(same phase), zero for s < s0.

    Seed 001 drives its 17-DOF model with a lateral sinusoid (0.05 m at 1 rad/s, i.e.
    0.159 Hz, for 20 s; 8 Hz and 12 Hz for the Sperling runs); the rig expresses it in
    distance so every wheelset sees the same wave delayed by its position over the
    speed. ``w`` is 1, or a raised-cosine ramp from 0 to 1 over ``taper_length_m`` after
    ``s0`` so that neither the value nor the slope steps.
    """

    def __init__(
        self,
        lateral_amplitude_m: float,
        wavelength_m: float,
        cross_level_amplitude_rad: float = 0.0,
        phase_rad: float = 0.0,
        start_distance_m: float = 0.0,
        taper_length_m: float = 0.0,
    ) -> None:
        spec = _spec(SinusoidalSpec, locals())
        self.lateral_amplitude_m = spec.lateral_amplitude_m
        self.wavelength_m = spec.wavelength()
        self.cross_level_amplitude_rad = spec.cross_level_amplitude_rad
        self.phase_rad = spec.phase_rad
        self.start_distance_m = spec.start_distance_m
        self.taper_length_m = spec.taper_length_m

    @classmethod
    def from_frequency(
        cls,
        lateral_amplitude_m: float,
        frequency_hz: float,
        speed_mps: float,
        **kwargs: float,
    ) -> SinusoidalExcitation:
        """The wave a wheelset at ``speed_mps`` meets at ``frequency_hz``: λ = V/f (seed 001)."""
        spec = _spec(SinusoidalSpec, {**locals(), **kwargs})
        return cls(lateral_amplitude_m, spec.wavelength(), **kwargs)

    def frequency_at_speed(self, speed_mps: float) -> float:
        """Excitation frequency (Hz) a wheelset sees at ``speed_mps``: V/λ."""
        return float(speed_mps) / self.wavelength_m

    def at_distance(self, distance_m: np.ndarray) -> Triple:
        s = _as_distance(distance_m)
        k = 2.0 * np.pi / self.wavelength_m
        rel = s - self.start_distance_m
        arg = k * rel + self.phase_rad
        sn, cs = np.sin(arg), np.cos(arg)
        active = rel >= 0.0
        if self.taper_length_m > 0.0:
            w, dwdu = _ramp(rel / self.taper_length_m)
            dw = dwdu / self.taper_length_m
        else:
            w, dw = np.ones_like(s), np.zeros_like(s)
        w = np.where(active, w, 0.0)
        dw = np.where(active, dw, 0.0)
        a = self.lateral_amplitude_m
        y = a * w * sn
        dy = a * (dw * sn + w * k * cs)
        theta = self.cross_level_amplitude_rad * w * sn
        return y, dy, theta

    def __repr__(self) -> str:
        return (
            f"SinusoidalExcitation(lateral_amplitude_m={self.lateral_amplitude_m}, "
            f"wavelength_m={self.wavelength_m}, "
            f"cross_level_amplitude_rad={self.cross_level_amplitude_rad}, "
            f"phase_rad={self.phase_rad}, start_distance_m={self.start_distance_m}, "
            f"taper_length_m={self.taper_length_m})"
        )


# ------------------------------------------------------------------ track spectra


@dataclass(frozen=True)
class TrackSpectrum:
    """German high-speed track irregularity spectrum (one-sided in wavenumber Ω, rad/m).

    alignment   S_a(Ω) = A_a·Ωc² / ((Ω² + Ωr²)(Ω² + Ωc²))                 [m²/(rad/m)]
    cross-level S_c(Ω) = (A_v/b²)·Ωc²·Ω² / ((Ω² + Ωr²)(Ω² + Ωc²)(Ω² + Ωs²)) [rad²/(rad/m)]

    with Ωc = 0.8246, Ωr = 0.0206, Ωs = 0.4380 rad/m, b = 0.75 m (half the lateral
    distance between the rails' contact points), and A_a, A_v per interference level.
    Variance of the irregularity = ∫ S(Ω) dΩ over the band (one-sided convention).
    """

    name: str
    a_a_m_rad: float  # A_a, m²·rad/m
    a_v_m_rad: float  # A_v, m²·rad/m
    omega_c_rad_per_m: float = 0.8246
    omega_r_rad_per_m: float = 0.0206
    omega_s_rad_per_m: float = 0.4380
    half_gauge_m: float = 0.75
    source: str = ""

    def alignment_psd(self, omega_rad_per_m: np.ndarray) -> np.ndarray:
        """S_a(Ω), m²/(rad/m)."""
        w2 = np.asarray(omega_rad_per_m, dtype=float) ** 2
        c2, r2 = self.omega_c_rad_per_m**2, self.omega_r_rad_per_m**2
        return self.a_a_m_rad * c2 / ((w2 + r2) * (w2 + c2))

    def cross_level_psd(self, omega_rad_per_m: np.ndarray) -> np.ndarray:
        """S_c(Ω), rad²/(rad/m) (cross-level as a roll angle)."""
        w2 = np.asarray(omega_rad_per_m, dtype=float) ** 2
        c2, r2 = self.omega_c_rad_per_m**2, self.omega_r_rad_per_m**2
        s2 = self.omega_s_rad_per_m**2
        return self.a_v_m_rad / self.half_gauge_m**2 * c2 * w2 / ((w2 + r2) * (w2 + c2) * (w2 + s2))


_GERMAN_SOURCE = (
    "German high-speed track spectrum (low/high interference), parameters as used in "
    "public vehicle-dynamics codes; see docs/excitation_and_metrics.md"
)

TRACK_SPECTRA: dict[str, TrackSpectrum] = {
    "german_low": TrackSpectrum("german_low", 2.119e-7, 4.032e-7, source=_GERMAN_SOURCE),
    "german_high": TrackSpectrum("german_high", 6.125e-7, 1.080e-6, source=_GERMAN_SOURCE),
}


# -------------------------------------------------------------- gridded profiles


class _GriddedProfile:
    """Alignment and cross-level sampled on a strictly increasing distance grid.

    Interpolated by a not-a-knot cubic spline (derivative = the spline's derivative) or
    piecewise linearly (derivative = the segment slope), so the slope returned is always
    the derivative of the alignment returned. Zero outside [first, last] distance.
    """

    def __init__(
        self,
        distance_m: np.ndarray,
        alignment_m: np.ndarray,
        cross_level_rad: np.ndarray,
        interpolation: str,
    ) -> None:
        if interpolation not in ("cubic", "linear"):
            raise ValueError(f"interpolation must be 'cubic' or 'linear', got {interpolation!r}")
        self.interpolation = interpolation
        self._s = np.asarray(distance_m, dtype=float)
        self._y = np.asarray(alignment_m, dtype=float)
        self._t = np.asarray(cross_level_rad, dtype=float)
        if interpolation == "cubic":
            # piecewise-cubic coefficients (highest power first) of a not-a-knot spline,
            # evaluated by Horner below: one search for alignment, slope and cross-level.
            c = CubicSpline(self._s, np.column_stack([self._y, self._t])).c  # (4, n-1, 2)
            self._coef = np.ascontiguousarray(np.moveaxis(c, 1, 0))  # (n-1, 4, 2)
        else:
            ds = np.diff(self._s)
            slope = np.column_stack([np.diff(self._y), np.diff(self._t)]) / ds[:, None]
            zeros = np.zeros_like(slope)
            base = np.column_stack([self._y[:-1], self._t[:-1]])
            self._coef = np.ascontiguousarray(np.stack([zeros, zeros, slope, base], axis=1))
        self._last = self._s.size - 2

    @property
    def start_m(self) -> float:
        return float(self._s[0])

    @property
    def end_m(self) -> float:
        return float(self._s[-1])

    def at_distance(self, distance_m: np.ndarray) -> Triple:
        s = _as_distance(distance_m)
        flat = s.ravel()
        inside = (flat >= self._s[0]) & (flat <= self._s[-1])
        idx = np.searchsorted(self._s, flat, side="right") - 1
        idx = np.minimum(np.maximum(idx, 0), self._last)
        u = (flat - self._s[idx])[:, None]
        a, b, c, d = np.moveaxis(self._coef[idx], 1, 0)  # each (k, 2): alignment, cross-level
        val = ((a * u + b) * u + c) * u + d
        slope = (3.0 * a[:, 0] * u[:, 0] + 2.0 * b[:, 0]) * u[:, 0] + c[:, 0]
        val[~inside] = 0.0
        slope[~inside] = 0.0
        return (
            val[:, 0].reshape(s.shape),
            slope.reshape(s.shape),
            val[:, 1].reshape(s.shape),
        )


def _taper_both_ends(s: np.ndarray, taper_length_m: float) -> np.ndarray:
    """Window 0→1 over the first and 1→0 over the last ``taper_length_m`` of grid ``s``."""
    if taper_length_m <= 0.0:
        return np.ones_like(s)
    w_start, _ = _ramp((s - s[0]) / taper_length_m)
    w_end, _ = _ramp((s[-1] - s) / taper_length_m)
    return w_start * w_end


class RandomTrackExcitation(_GriddedProfile):
    """Stationary random alignment and cross-level synthesised from a one-sided track PSD.

    Harmonic superposition on the periodic grid of the track length L (inverse FFT):
    components at Ω_k = 2πk/L inside the wavelength band [min_wavelength_m,
    max_wavelength_m], amplitude sqrt(2·S(Ω_k)·ΔΩ) with ΔΩ = 2π/L, phases uniform on
    [0, 2π) from ``numpy.random.default_rng(seed)`` (alignment and cross-level from
    independent streams). Over the full length the sample variance therefore equals
    Σ S(Ω_k)ΔΩ, the rectangle-rule value of ∫ S dΩ over the band. Sampled every
    ``grid_step_m`` (default λ_min/16), interpolated by a cubic spline (or linearly).
    Zero beyond [start_distance_m, start_distance_m + length_m]; an optional
    raised-cosine taper of ``taper_length_m`` at both ends removes the steps there.
    """

    def __init__(
        self,
        spectrum: str,
        seed: int,
        length_m: float = 2000.0,
        min_wavelength_m: float = 1.0,
        max_wavelength_m: float = 150.0,
        grid_step_m: float | None = None,
        start_distance_m: float = 0.0,
        taper_length_m: float = 20.0,
        interpolation: str = "cubic",
        alignment_scale: float = 1.0,
        cross_level_scale: float = 1.0,
    ) -> None:
        if spectrum not in TRACK_SPECTRA:
            raise ValueError(
                f"unknown track spectrum {spectrum!r}; known: {', '.join(sorted(TRACK_SPECTRA))}"
            )
        seed = int(seed) if isinstance(seed, np.integer) else seed
        spec = _spec(RandomTrackSpec, locals())
        self.spectrum = TRACK_SPECTRA[spectrum]
        self.seed = spec.seed
        self.length_m = spec.length_m
        lam_min, lam_max = spec.min_wavelength_m, spec.max_wavelength_m
        self.min_wavelength_m, self.max_wavelength_m = lam_min, lam_max
        step = spec.grid_step()
        taper = self.taper_length_m = spec.taper_length_m
        self.start_distance_m = spec.start_distance_m
        self.alignment_scale = spec.alignment_scale
        self.cross_level_scale = spec.cross_level_scale

        n = int(math.ceil(self.length_m / step))
        n += n % 2  # even number of samples
        self.grid_step_m = self.length_m / n
        period = self.length_m
        k = np.arange(n // 2 + 1)
        omega = 2.0 * np.pi * k / period
        d_omega = 2.0 * np.pi / period
        band = (omega >= 2.0 * np.pi / lam_max * (1 - 1e-12)) & (
            omega <= 2.0 * np.pi / lam_min * (1 + 1e-12)
        )
        band[0] = False
        band[-1] = False  # never the Nyquist bin (its cosine has no free phase)
        self.wavenumbers_rad_per_m = omega[band]
        self.d_omega_rad_per_m = d_omega

        rng_a, rng_c = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
        s_grid = np.arange(n) * self.grid_step_m  # periodic grid, last point excluded

        def synth(psd: np.ndarray, rng: np.random.Generator) -> np.ndarray:
            amp = np.zeros(k.size)
            amp[band] = np.sqrt(2.0 * psd[band] * d_omega)
            phase = rng.uniform(0.0, 2.0 * np.pi, size=k.size)
            spec = amp * np.exp(1j * phase) * (n / 2.0)
            return np.fft.irfft(spec, n=n)  # Σ amp_k cos(Ω_k s + φ_k)

        with np.errstate(divide="ignore"):
            s_a = self.spectrum.alignment_psd(omega)
            s_c = self.spectrum.cross_level_psd(omega)
        y = self.alignment_scale * synth(s_a, rng_a)
        t = self.cross_level_scale * synth(s_c, rng_c)
        # close the period so the grid spans exactly [0, L]
        s_full = np.append(s_grid, period)
        y_full, t_full = np.append(y, y[0]), np.append(t, t[0])
        self.untapered_alignment_m = y
        self.untapered_cross_level_rad = t
        w = _taper_both_ends(s_full, taper)
        super().__init__(
            s_full + self.start_distance_m, y_full * w, t_full * w, interpolation=interpolation
        )

    def target_variance(self) -> tuple[float, float]:
        """Σ S(Ω_k)·ΔΩ over the synthesised band: (alignment m², cross-level rad²)."""
        om = self.wavenumbers_rad_per_m
        dw = self.d_omega_rad_per_m
        return (
            float(np.sum(self.spectrum.alignment_psd(om)) * dw * self.alignment_scale**2),
            float(np.sum(self.spectrum.cross_level_psd(om)) * dw * self.cross_level_scale**2),
        )

    def __repr__(self) -> str:
        return (
            f"RandomTrackExcitation(spectrum={self.spectrum.name!r}, seed={self.seed}, "
            f"length_m={self.length_m}, min_wavelength_m={self.min_wavelength_m}, "
            f"max_wavelength_m={self.max_wavelength_m}, grid_step_m={self.grid_step_m}, "
            f"taper_length_m={self.taper_length_m})"
        )


# ---------------------------------------------------------------------- measured

MEASURED_COLUMNS = ("distance_m", "alignment_m", "cross_level_rad")


class MeasuredExcitation(_GriddedProfile):
    """Alignment and cross-level read from a CSV file (format in docs/excitation_and_metrics.md).

    Lines starting with ``#`` are comments; the first other line is the header
    ``distance_m,alignment_m,cross_level_rad`` (that order); then one row per sample,
    distance strictly increasing, all values finite. Zero outside the file's distance
    range; an optional raised-cosine taper over ``taper_length_m`` at both ends.
    A bad row raises ValueError naming the file, its line number and the value.
    """

    def __init__(
        self,
        path: str | Path,
        taper_length_m: float = 0.0,
        interpolation: str = "cubic",
        offset_m: float = 0.0,
    ) -> None:
        spec = _spec(MeasuredSpec, {**locals(), "file": str(path)})
        self.path = Path(path)
        self.taper_length_m = spec.taper_length_m
        self.offset_m = spec.offset_m
        s, y, t = _read_measured_csv(self.path)
        if 2.0 * self.taper_length_m > s[-1] - s[0]:
            raise ValueError(
                f"taper_length_m ({taper_length_m!r}) must be <= half the file's length "
                f"({(s[-1] - s[0]) / 2} m) in {self.path}"
            )
        w = _taper_both_ends(s, self.taper_length_m)
        super().__init__(s + self.offset_m, y * w, t * w, interpolation=interpolation)

    def __repr__(self) -> str:
        return f"MeasuredExcitation(path={str(self.path)!r}, taper_length_m={self.taper_length_m})"


def _read_measured_csv(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if not path.is_file():
        raise ValueError(f"measured excitation file not found: {path}")
    rows: list[tuple[float, float, float]] = []
    header_seen = False
    prev_s = -math.inf
    with path.open(encoding="utf-8") as fh:
        for lineno, raw in enumerate(fh, start=1):
            line = raw.strip()
            if not line or line.startswith("#"):
                continue
            fields = [f.strip() for f in line.split(",")]
            if not header_seen:
                if tuple(fields) != MEASURED_COLUMNS:
                    raise ValueError(
                        f"{path}:{lineno}: header must be {','.join(MEASURED_COLUMNS)}, "
                        f"got {line!r}"
                    )
                header_seen = True
                continue
            if len(fields) != 3:
                raise ValueError(f"{path}:{lineno}: expected 3 values, got {len(fields)}: {line!r}")
            values = []
            for name, text in zip(MEASURED_COLUMNS, fields, strict=True):
                try:
                    v = float(text)
                except ValueError:
                    raise ValueError(f"{path}:{lineno}: {name} is not a number: {text!r}") from None
                if not math.isfinite(v):
                    raise ValueError(f"{path}:{lineno}: {name} is not finite: {text!r}")
                values.append(v)
            if values[0] <= prev_s:
                raise ValueError(
                    f"{path}:{lineno}: distance_m must increase strictly, got {values[0]!r} "
                    f"after {prev_s!r}"
                )
            prev_s = values[0]
            rows.append((values[0], values[1], values[2]))
    if not header_seen:
        raise ValueError(f"{path}: no header line {','.join(MEASURED_COLUMNS)}")
    if len(rows) < 2:
        raise ValueError(f"{path}: needs at least 2 data rows, got {len(rows)}")
    arr = np.array(rows)
    return arr[:, 0], arr[:, 1], arr[:, 2]


def write_measured_csv(
    path: str | Path,
    distance_m: np.ndarray,
    alignment_m: np.ndarray,
    cross_level_rad: np.ndarray,
    comments: tuple[str, ...] = (),
) -> None:
    """Write the measured-excitation CSV format that MeasuredExcitation reads."""
    s, y, t = (
        np.asarray(a, dtype=float).ravel() for a in (distance_m, alignment_m, cross_level_rad)
    )
    if not (s.size == y.size == t.size):
        raise ValueError(f"column lengths differ: {s.size}, {y.size}, {t.size}")
    with Path(path).open("w", encoding="utf-8") as fh:
        for c in comments:
            fh.write(f"# {c}\n")
        fh.write(",".join(MEASURED_COLUMNS) + "\n")
        for a, b, c in zip(s, y, t, strict=True):
            fh.write(f"{a:.4f},{b:.6e},{c:.6e}\n")


# ---------------------------------------------------------------------- factory


def _spec(kind: type[Schema], arguments: dict[str, Any]) -> Any:
    """A constructor's arguments validated by the excitation file's own schema
    (rig_common.config_files), so the Python API and the files share one rule set."""
    fields = kind.model_fields
    values = {k: v for k, v in arguments.items() if k in fields and k != "type" and v is not None}
    return validate_config(kind, values, f"{kind.model_fields['type'].default} excitation")


def _resolve_measured_file(name: str) -> Path:
    p = Path(name).expanduser()
    if p.is_file():
        return p

    candidate = config_dir() / "excitation" / name
    if candidate.is_file():
        return candidate
    raise ValueError(f"measured excitation file {name!r} not found (tried {p} and {candidate})")


def make_excitation(spec: Mapping[str, Any] | None) -> Excitation:
    """Build an excitation from a YAML-able dict with a ``type`` key.

    Examples: ``{"type": "none"}``;
    ``{"type": "sinusoidal", "lateral_amplitude_m": 0.003, "wavelength_m": 20}`` (or
    ``frequency_hz`` + ``speed_mps`` instead of ``wavelength_m``);
    ``{"type": "random", "spectrum": "german_low", "seed": 1, "length_m": 2000}``;
    ``{"type": "measured", "file": "measured_example.csv"}`` (a path, or a name in
    ``config/excitation/``). Unknown type, unknown or missing key → ValueError naming it.
    """
    if spec is None:
        return NoExcitation()
    if not isinstance(spec, Mapping):
        raise ValueError(f"excitation spec must be a mapping, got {type(spec).__name__}")
    checked = excitation_spec(dict(spec))
    args = checked.model_dump(exclude={"type"}, exclude_unset=True)
    if isinstance(checked, NoExcitationSpec):
        return NoExcitation()
    if isinstance(checked, SinusoidalSpec):
        for key in ("wavelength_m", "frequency_hz", "speed_mps"):
            args.pop(key, None)
        return SinusoidalExcitation(wavelength_m=checked.wavelength(), **args)
    if isinstance(checked, RandomTrackSpec):
        return RandomTrackExcitation(**args)
    path = _resolve_measured_file(str(args.pop("file")))
    return MeasuredExcitation(path, **args)
