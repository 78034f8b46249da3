"""The configuration files, declared once: MR damper sets, yaw dampers and scenarios
(config/dampers, config/scenarios; docs/campaigns.md), on the pydantic machinery of
rig_common.config_schema. The cores and studies build their own types from a validated
section; every rule about what a file may say lives here.

Vehicle files are declared from the vehicle core's own parameter table
(rig_sim.core.vehicle, :func:`vehicle_section`); node parameters from their ParamSpec
tables (rig_common.parameter_spec).
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from numpy.polynomial import polynomial
from pydantic import BeforeValidator, ConfigDict, Field, create_model, model_validator

from rig_common.config_errors import UNSET
from rig_common.config_schema import (
    KeyRule,
    NonNegative,
    NonNegativeInteger,
    Number,
    NumberList,
    NumberOrInfinity,
    Positive,
    PositiveInteger,
    Schema,
    one_or_many,
    validate_config,
)

NODE_NAMES = ("rig_sim", "damper_ctrl", "current_driver")
MR_DAMPER_MODELS = ("spencer1997", "large_scale")
STRATEGIES = ("skyhook", "groundhook", "hybrid", "passive_off", "passive_on", "constant")
# (Literal[TUPLE] is Literal of its items: each tuple above is the one list of names)

AtLeastOne = Annotated[Number, Field(ge=1)]
Notes = dict[str, Any]

# ------------------------------------------------------------------ MR dampers


class CommandSection(Schema):
    """The damper's command: unit (A: coil current; V: Spencer 1997's voltage) and maximum."""

    unit: Literal["A", "V"]
    max: Positive


class DriverSection(Schema):
    """The current driver stored with a damper set (damper_ctrl.core.driver)."""

    time_constant_s: NonNegative
    slew_rate_a_per_s: Positive
    watchdog_timeout_s: Positive


class BoucWenParameters(Schema):
    """The Bouc-Wen part every MR model shares (Spencer 1997; seed 000 Eq. 6.3): ``A``,
    ``n`` and the ``gamma``/``beta`` pair, named per model (``gamma_key``, ``beta_key``).
    z stays bounded (gamma + beta > 0), and the linearly implicit step needs a
    non-negative hysteretic decay (gamma >= |beta|)."""

    gamma_key: ClassVar[str]
    beta_key: ClassVar[str]
    A: Positive
    n: AtLeastOne

    @model_validator(mode="after")
    def _bounded(self) -> BoucWenParameters:
        gamma, beta = getattr(self, self.gamma_key), getattr(self, self.beta_key)
        if gamma + beta <= 0:
            rule = f"gamma + beta = {gamma + beta} must be > 0 (bounded z)"
            raise KeyRule(self.gamma_key, gamma, rule)
        if gamma < abs(beta):
            raise KeyRule(self.gamma_key, gamma, f"must be >= |beta| = {abs(beta)}")
        return self


class SpencerParameters(BoucWenParameters):
    """Modified Bouc-Wen coefficients, Spencer 1997 (SI units, voltage in V)."""

    gamma_key: ClassVar[str] = "gamma_per_m2"
    beta_key: ClassVar[str] = "beta_per_m2"
    c0a_ns_per_m: Positive
    c0b_ns_per_m_v: NonNegative
    k0_n_per_m: NonNegative
    c1a_ns_per_m: Positive
    c1b_ns_per_m_v: NonNegative
    k1_n_per_m: NonNegative
    x0_m: Number
    alpha_a_n_per_m: NonNegative
    alpha_b_n_per_m_v: NonNegative
    gamma_per_m2: Number
    beta_per_m2: Number
    eta_per_s: Positive

    @model_validator(mode="after")
    def _voltage_acts(self) -> SpencerParameters:
        if self.alpha_b_n_per_m_v + self.c0b_ns_per_m_v + self.c1b_ns_per_m_v <= 0:
            raise KeyRule("alpha_b_n_per_m_v", self.alpha_b_n_per_m_v, "no voltage effect")
        return self


class LargeScaleParameters(BoucWenParameters):
    """Seed 000 Eq. 6.1-6.3; the lists are polynomials in current (A), ascending powers."""

    gamma_key: ClassVar[str] = "gamma"
    beta_key: ClassVar[str] = "beta"
    alpha_n: NumberList
    a1_ns_per_m: NumberList
    a2_s_per_m: NumberList
    p: Positive
    k0_n_per_m: NonNegative
    x0_m: Number
    m0_kg: NonNegative
    f0_n: Number
    gamma: Number
    beta: Number


class MRDamperFile(Schema):
    """An MR damper set, config/dampers/NAME.yaml (docs/dampers.md); ``parameters`` are
    the model's own section (:func:`mr_damper_file` picks the class by ``model``)."""

    name: str | None = None
    model: Literal[MR_DAMPER_MODELS]
    description: str = ""
    source: Any = None
    command: CommandSection
    max_stroke_rate_m_s: Positive = 0.5
    default_substeps: PositiveInteger = 20
    parameters: dict[str, Any]
    driver: DriverSection | None = None
    notes: Notes = Field(default_factory=dict)

    @model_validator(mode="after")
    def _rules(self) -> MRDamperFile:
        unit = "V" if self.model == "spencer1997" else "A"
        if self.command.unit != unit:
            raise KeyRule(
                "command.unit", self.command.unit, f"model {self.model} is driven in {unit}"
            )
        if isinstance(self.parameters, LargeScaleParameters):
            _large_scale_over_range(self.parameters, self.command.max, self.max_stroke_rate_m_s)
        return self


class SpencerDamperFile(MRDamperFile):
    model: Literal["spencer1997"]
    parameters: SpencerParameters


class LargeScaleDamperFile(MRDamperFile):
    model: Literal["large_scale"]
    parameters: LargeScaleParameters


def mr_damper_file(data: Any) -> type[MRDamperFile]:
    """The schema of an MR damper mapping, by its ``model`` (the base class, whose
    ``model`` check then fails, for a missing or unknown one)."""
    model = data.get("model") if isinstance(data, dict) else None
    files = {"spencer1997": SpencerDamperFile, "large_scale": LargeScaleDamperFile}
    return files.get(model, MRDamperFile) if isinstance(model, str) else MRDamperFile


def _large_scale_over_range(c: LargeScaleParameters, max_current_a: float, max_rate_m_s: float):
    """Over [0, max current]: alpha, a1, a2 >= 0; alpha and a1 do not fall; shear
    thinning keeps c0(v)·v rising up to the design rate: d/dv[v exp(-(a2 v)^p)] >= 0,
    i.e. p (a2 v)^p <= 1 (seed 000 Eq. 6.2)."""
    grid = np.linspace(0.0, max_current_a, 201)
    for key in ("alpha_n", "a1_ns_per_m", "a2_s_per_m"):
        values = polynomial.polyval(grid, getattr(c, key))
        if np.any(values < 0):
            at = float(grid[np.argmin(values)])
            raise KeyRule(f"parameters.{key}", getattr(c, key), f"negative at {at:.3f} A")
        if key != "a2_s_per_m" and np.any(np.diff(values) < 0):
            rule = f"must not decrease on [0, {max_current_a}] A"
            raise KeyRule(f"parameters.{key}", getattr(c, key), rule)
    a2 = polynomial.polyval(grid, c.a2_s_per_m)
    worst = float(np.max(c.p * (a2 * max_rate_m_s) ** c.p))
    if worst > 1.0 + 1e-12:
        rule = (
            f"shear thinning makes the force fall with rate below max_stroke_rate_m_s="
            f"{max_rate_m_s} (p (a2 v)^p = {worst:.3f} > 1)"
        )
        raise KeyRule("parameters.a2_s_per_m", c.a2_s_per_m, rule)


# ------------------------------------------------------------------ yaw dampers


def _rising_curve(xs_key: str, xs: list[float], forces: list[float]) -> None:
    """A Maxwell damper curve: equal counts, starts at (0, 0), strictly increasing."""
    if len(xs) != len(forces):
        raise KeyRule("force_n", forces, f"needs as many points as {xs_key} ({len(xs)})")
    if xs[0] != 0.0 or forces[0] != 0.0:
        raise KeyRule(xs_key, xs, "the curve must start at 0 (and force_n at 0)")
    if np.any(np.diff(xs) <= 0):
        raise KeyRule(xs_key, xs, "must strictly increase")
    if np.any(np.diff(forces) <= 0):
        raise KeyRule("force_n", forces, "must strictly increase")


CurvePoints = Annotated[list[Number], Field(min_length=2)]


class RisingCurve(Schema):
    """A Maxwell yaw damper curve (seed 002 §3.2): ``force_n`` against the ``abscissa``
    field, from (0, 0), strictly increasing, then the final slope."""

    abscissa: ClassVar[str]
    force_n: CurvePoints

    @model_validator(mode="after")
    def _rules(self) -> RisingCurve:
        _rising_curve(self.abscissa, getattr(self, self.abscissa), self.force_n)
        return self


class SpringCurve(RisingCurve):
    """The series spring: force against deflection."""

    abscissa: ClassVar[str] = "deflection_m"
    deflection_m: CurvePoints
    final_stiffness_n_per_m: Positive


class DashpotCurve(RisingCurve):
    """The dashpot: force against rate."""

    abscissa: ClassVar[str] = "rate_m_s"
    rate_m_s: CurvePoints
    final_damping_ns_per_m: Positive


class YawDamperFile(Schema):
    """A ``model: maxwell`` yaw damper set, config/dampers/NAME.yaml."""

    name: str | None = None
    model: Literal["maxwell"]
    description: str = ""
    source: Any = None
    spring: SpringCurve
    dashpot: DashpotCurve
    arm_m: Positive = 1.35
    notes: Notes = Field(default_factory=dict)


# ------------------------------------------------------------------ scenarios


def _strategy_name(value: Any) -> Any:
    """A controller written as its strategy name alone (``- passive_on``)."""
    return {"strategy": value} if isinstance(value, str) else value


class ControllerEntry(Schema):
    """One damper-controller setting of a scenario (docs/campaigns.md)."""

    label: str | None = None
    strategy: Literal[STRATEGIES]
    current_a: NonNegative | None = None
    variant: str | None = None
    alpha: Number | None = None

    @model_validator(mode="after")
    def _rules(self) -> ControllerEntry:
        if self.strategy == "constant" and self.current_a is None:
            raise KeyRule("current_a", UNSET, "strategy constant needs current_a")
        return self


Controllers = list[Annotated[ControllerEntry, BeforeValidator(_strategy_name)]]
Integers = Annotated[list[int], BeforeValidator(one_or_many), Field(min_length=1)]
PositiveList = Annotated[list[Positive], BeforeValidator(one_or_many), Field(min_length=1)]
NonNegativeList = Annotated[list[NonNegative], BeforeValidator(one_or_many)]
NodeName = Literal[NODE_NAMES]


class ScenarioFile(Schema):
    """A campaign's scenario, config/scenarios/NAME.yaml (docs/campaigns.md, every key)."""

    name: str | None = None
    description: str = ""
    vehicle: str = "high_speed_train"
    parameter_file: str | None = None
    speeds_kmh: PositiveList = [200.0]
    currents_a: NonNegativeList = []
    controllers: Controllers = []
    excitation: str | dict[str, Any] = "none"
    duration_s: Positive = 3.0
    discard_s: NonNegative | None = None  # default min(1, duration_s / 3)
    tail_s: Positive | None = None  # default min(1, duration_s - discard_s)
    seeds: Integers = [1]
    initial_wheelset_lateral_m: Number = 0.0
    nonlinear_contact: bool = True
    overrides: dict[NodeName, dict[str, Any]] = {}
    history_decimation: PositiveInteger = 5
    bifurcation: dict[str, Any] | None = None
    linear: dict[str, Any] | None = None
    random_track: dict[str, Any] | None = None

    @model_validator(mode="after")
    def _rules(self) -> ScenarioFile:
        if not self.currents_a and not self.controllers:
            raise KeyRule("controllers", UNSET, "no controller: give currents_a and/or controllers")
        if self.discard_s is not None and self.discard_s >= self.duration_s:
            raise KeyRule("discard_s", self.discard_s, f"must be < duration_s = {self.duration_s}")
        if self.tail_s is not None and self.tail_s > self.duration_s:
            raise KeyRule("tail_s", self.tail_s, f"must be <= duration_s = {self.duration_s}")
        labels = [label for label, _ in self.controller_settings()]
        if len(set(labels)) != len(labels):
            raise KeyRule("controllers", labels, "controller labels must be distinct")
        return self

    def controller_settings(self) -> list[tuple[str, ControllerEntry]]:
        """(label, setting) of every controller: ``currents_a`` first (constant, labelled
        "0.5 A"), then ``controllers`` (labelled by ``label``, else current or strategy)."""
        constant = [
            (f"{current:g} A", ControllerEntry(strategy="constant", current_a=current))
            for current in self.currents_a
        ]
        listed = [
            (
                entry.label
                or (f"{entry.current_a:g} A" if entry.strategy == "constant" else entry.strategy),
                entry,
            )
            for entry in self.controllers
        ]
        return constant + listed


# ------------------------------------------------------------------ vehicles

DOF_KINDS = ("lateral", "yaw", "roll")
REQUIRED = object()  # a vehicle parameter without a default
INF_OK = "inf_ok"  # a vehicle parameter flag: +inf allowed (a rigid series spring, a flat track)
ZERO_OK = "zero_ok"  # a vehicle parameter flag: 0 allowed
DofList = list[Literal[DOF_KINDS]]


class Topology(Schema):
    """A vehicle's bodies and degrees of freedom (docs/vehicles.md)."""

    bogies: Annotated[int, Field(ge=0, le=2)] = 2
    wheelsets_per_bogie: NonNegativeInteger = 2
    wheelsets: NonNegativeInteger = 1  # used only when bogies == 0
    carbody: bool = True
    wheelset_dofs: DofList = ["lateral", "yaw"]
    bogie_dofs: DofList = ["lateral", "yaw", "roll"]
    carbody_dofs: DofList = ["lateral", "yaw", "roll"]

    @model_validator(mode="after")
    def _rules(self) -> Topology:
        if self.bogies == 0 and self.carbody:
            raise KeyRule("carbody", True, "needs bogies > 0")
        if set(self.wheelset_dofs) != {"lateral", "yaw"}:
            rule = (
                "must be [lateral, yaw] (wheelset roll follows from the contact geometry "
                "and is not an independent DOF)"
            )
            raise KeyRule("wheelset_dofs", self.wheelset_dofs, rule)
        return self

    def sections(self) -> set[str]:
        """The parameter sections this topology needs."""
        needed = {"wheelset", "primary", "contact"}
        if self.bogies > 0:
            needed |= {"bogie", "secondary"}
        if self.carbody:
            needed.add("carbody")
        return needed


def vehicle_parameter(default: Any, flags: tuple[str, ...]) -> tuple[Any, Any]:
    """(type, field) of one vehicle parameter: > 0, or >= 0 with ZERO_OK; finite unless
    INF_OK; required when ``default`` is REQUIRED."""
    kind = NumberOrInfinity if INF_OK in flags else Number
    bound = {"ge": 0} if ZERO_OK in flags else {"gt": 0}
    return Annotated[kind, Field(**bound)], (... if default is REQUIRED else default)


def vehicle_file(table: dict[str, tuple[Any, tuple[str, ...]]]) -> type[Schema]:
    """The schema of a vehicle file, from the vehicle core's parameter table (dotted key
    → (default or REQUIRED, flags)): one section model per group, each optional here
    (:class:`VehicleFileRules` says which the topology needs)."""
    sections: dict[str, dict[str, Any]] = {}
    for key, (default, flags) in table.items():
        section, leaf = key.split(".", 1)
        sections.setdefault(section, {})[leaf] = vehicle_parameter(default, flags)
    models = {
        section: create_model(f"{section.title()}Parameters", __base__=Schema, **fields)
        for section, fields in sections.items()
    }
    return create_model(
        "VehicleFile",
        __base__=VehicleFileRules,
        **{section: (model | None, None) for section, model in models.items()},
    )


class VehicleFileRules(Schema):
    """What every vehicle file has besides its parameter sections."""

    name: str | None = None
    description: str = ""
    notes: list[str] = []
    topology: Topology = Topology()

    @model_validator(mode="after")
    def _needed_sections(self) -> VehicleFileRules:
        needed = sorted(self.topology.sections())
        for section in needed:
            if getattr(self, section, None) is None:
                rule = f"missing (this topology needs {', '.join(needed)})"
                raise KeyRule(section, UNSET, rule)
        return self


# ------------------------------------------------------------------ excitation

Interpolation = Literal["cubic", "linear"]


class NoExcitationSpec(Schema):
    """Ideal track."""

    type: Literal["none"] = "none"


class SinusoidalSpec(Schema):
    """A lateral (and cross-level) sinusoid in distance, seed 001: give the wavelength,
    or the frequency met at a speed (λ = V/f)."""

    type: Literal["sinusoidal"] = "sinusoidal"
    lateral_amplitude_m: Number
    wavelength_m: Positive | None = None
    frequency_hz: Positive | None = None
    speed_mps: Positive | None = None
    cross_level_amplitude_rad: Number = 0.0
    phase_rad: Number = 0.0
    start_distance_m: Number = 0.0
    taper_length_m: NonNegative = 0.0

    @model_validator(mode="after")
    def _rules(self) -> SinusoidalSpec:
        by_frequency = (self.frequency_hz, self.speed_mps)
        if (self.wavelength_m is None) == (by_frequency == (None, None)):
            rule = "give either wavelength_m or both frequency_hz and speed_mps"
            raise KeyRule(
                "wavelength_m", UNSET if self.wavelength_m is None else self.wavelength_m, rule
            )
        if self.wavelength_m is None and None in by_frequency:
            raise KeyRule("frequency_hz", self.frequency_hz, "needs speed_mps too (λ = V/f)")
        return self

    def wavelength(self) -> float:
        """λ in m: given, or V/f."""
        if self.wavelength_m is not None:
            return self.wavelength_m
        return self.speed_mps / self.frequency_hz


class RandomTrackSpec(Schema):
    """A random track from an irregularity spectrum (docs/excitation_and_metrics.md)."""

    type: Literal["random"] = "random"
    spectrum: str
    seed: NonNegativeInteger
    length_m: Positive = 2000.0
    min_wavelength_m: Positive = 1.0
    max_wavelength_m: Positive = 150.0
    grid_step_m: Positive | None = None  # default min_wavelength_m / 16
    start_distance_m: Number = 0.0
    taper_length_m: NonNegative = 20.0
    interpolation: Interpolation = "cubic"
    alignment_scale: Number = 1.0
    cross_level_scale: Number = 1.0

    @model_validator(mode="after")
    def _rules(self) -> RandomTrackSpec:
        low, high = self.min_wavelength_m, self.max_wavelength_m
        if high <= low:
            raise KeyRule("max_wavelength_m", high, f"must exceed min_wavelength_m = {low}")
        if high > self.length_m:
            raise KeyRule("max_wavelength_m", high, f"must not exceed length_m = {self.length_m}")
        if self.grid_step() > low / 2.0:
            rule = f"must be <= min_wavelength_m/2 = {low / 2.0} to resolve the band (Nyquist)"
            raise KeyRule("grid_step_m", self.grid_step_m, rule)
        if 2.0 * self.taper_length_m > self.length_m:
            rule = f"must be <= length_m/2 = {self.length_m / 2}"
            raise KeyRule("taper_length_m", self.taper_length_m, rule)
        return self

    def grid_step(self) -> float:
        return self.min_wavelength_m / 16.0 if self.grid_step_m is None else self.grid_step_m


class MeasuredSpec(Schema):
    """Measured irregularities from a CSV file (seed 003 §3.5)."""

    type: Literal["measured"] = "measured"
    file: str
    taper_length_m: NonNegative = 0.0
    interpolation: Interpolation = "cubic"
    offset_m: Number = 0.0


EXCITATION_SPECS: dict[str, type[Schema]] = {
    "none": NoExcitationSpec,
    "sinusoidal": SinusoidalSpec,
    "random": RandomTrackSpec,
    "measured": MeasuredSpec,
}


class ExcitationType(Schema):
    """Only the ``type`` of an excitation mapping (for its error when unknown)."""

    model_config = ConfigDict(extra="allow")
    type: Literal[tuple(EXCITATION_SPECS)]


def excitation_spec(data: Any, source: str = "excitation") -> Schema:
    """An excitation mapping validated as its ``type``'s spec; ConfigError."""
    kind = validate_config(ExcitationType, data, source).type
    return validate_config(EXCITATION_SPECS[kind], data, source)
