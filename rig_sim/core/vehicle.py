"""Vehicle configurations: YAML loader, validation, dotted-key overrides, model builder.

A vehicle file (``config/vehicles/NAME.yaml``) has a ``topology`` block (counts and DOF
sets) and numeric parameter groups (``carbody``, ``bogie``, ``wheelset``, ``primary``,
``secondary``, ``contact``). Every numeric value is addressed by a dotted key such as
``secondary.lateral_damping_ns_per_m``; :func:`parameter_keys` lists them for sweeps and
sensitivity studies. Per-element conventions: primary values are per axle box, secondary
spring values per bogie side, ``secondary.lateral_damping_ns_per_m`` per damper (two per
bogie, left and right), yaw damper values per bogie side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import TypeAdapter

from rig_common.config_errors import load_yaml
from rig_common.config_files import (
    INF_OK,
    REQUIRED,
    ZERO_OK,
    vehicle_file,
    vehicle_parameter,
)
from rig_common.config_schema import validate_config, validate_value
from rig_common.resources import resolve_config
from rig_sim.core.model import (
    DEFAULT_NOMINAL_CONTACT_ANGLE_RAD,
    DOF_KINDS,
    GRAVITY_MPS2,
    Body,
    ContactElement,
    DamperInput,
    LateralModel,
    MaxwellElement,
    SuspensionElement,
)

# key -> (default or REQUIRED, flags); flags: INF_OK allows +inf; ZERO_OK allows 0.
# The vehicle file's schema is generated from this table (rig_common.config_files).
_SCHEMA: dict[str, tuple[Any, tuple[str, ...]]] = {
    # carbody (needed when topology.carbody is true)
    "carbody.mass_kg": (REQUIRED, ()),
    "carbody.roll_inertia_kgm2": (REQUIRED, ()),
    "carbody.yaw_inertia_kgm2": (REQUIRED, ()),
    "carbody.cog_height_m": (REQUIRED, ()),
    # bogie frames (needed when topology.bogies > 0)
    "bogie.mass_kg": (REQUIRED, ()),
    "bogie.roll_inertia_kgm2": (REQUIRED, ()),
    "bogie.yaw_inertia_kgm2": (REQUIRED, ()),
    "bogie.cog_height_m": (REQUIRED, ()),
    "bogie.semi_wheelbase_m": (REQUIRED, ()),
    "bogie.semi_spacing_m": (REQUIRED, (ZERO_OK,)),
    # wheelsets
    "wheelset.mass_kg": (REQUIRED, ()),
    "wheelset.yaw_inertia_kgm2": (REQUIRED, ()),
    "wheelset.rolling_radius_m": (REQUIRED, ()),
    "wheelset.semi_contact_distance_m": (REQUIRED, ()),
    "wheelset.spacing_m": (0.0, (ZERO_OK,)),  # only for wheelsets on a fixed frame
    # primary suspension, per axle box
    "primary.longitudinal_stiffness_n_per_m": (REQUIRED, (ZERO_OK,)),
    "primary.lateral_stiffness_n_per_m": (REQUIRED, (ZERO_OK,)),
    "primary.vertical_stiffness_n_per_m": (0.0, (ZERO_OK,)),
    "primary.longitudinal_damping_ns_per_m": (0.0, (ZERO_OK,)),
    "primary.lateral_damping_ns_per_m": (0.0, (ZERO_OK,)),
    "primary.vertical_damping_ns_per_m": (0.0, (ZERO_OK,)),
    "primary.semi_lateral_spacing_m": (REQUIRED, ()),
    "primary.height_m": (-1.0, (ZERO_OK,)),  # default: wheelset axle height (rolling radius)
    "primary.yaw_stiffness_nm_per_rad": (0.0, (ZERO_OK,)),  # extra torsional, per wheelset
    # secondary suspension (needed when topology.bogies > 0)
    "secondary.longitudinal_stiffness_n_per_m": (REQUIRED, (ZERO_OK,)),
    "secondary.lateral_stiffness_n_per_m": (REQUIRED, (ZERO_OK,)),
    "secondary.vertical_stiffness_n_per_m": (REQUIRED, (ZERO_OK,)),
    "secondary.longitudinal_damping_ns_per_m": (0.0, (ZERO_OK,)),
    "secondary.lateral_damping_ns_per_m": (REQUIRED, (ZERO_OK,)),
    "secondary.vertical_damping_ns_per_m": (0.0, (ZERO_OK,)),
    "secondary.semi_lateral_spacing_m": (REQUIRED, ()),
    "secondary.height_m": (REQUIRED, ()),
    "secondary.lateral_damper_height_m": (-1.0, (ZERO_OK,)),  # default secondary.height_m
    "secondary.lateral_damper_semi_spacing_m": (-1.0, (ZERO_OK,)),  # default semi_lateral
    "secondary.anti_roll_stiffness_nm_per_rad": (0.0, (ZERO_OK,)),
    "secondary.yaw_damper_series_stiffness_n_per_m": (math.inf, (INF_OK,)),
    "secondary.yaw_damper_damping_ns_per_m": (0.0, (ZERO_OK,)),
    "secondary.yaw_damper_semi_spacing_m": (-1.0, (ZERO_OK,)),  # default semi_lateral
    # wheel–roller contact
    "contact.conicity": (REQUIRED, (ZERO_OK,)),
    "contact.longitudinal_creep_n": (REQUIRED, ()),  # f11 per wheel
    "contact.lateral_creep_n": (REQUIRED, ()),  # f22 per wheel
    "contact.spin_creep_nm": (0.0, (ZERO_OK,)),  # f23 per wheel
    "contact.roller_radius_m": (math.inf, (INF_OK,)),
    "contact.gravitational_stiffness_factor": (1.0, (ZERO_OK,)),
    # contact angle of the centred wheelset (roller-rig creepage and gravitational yaw
    # terms, docs/physics.md §3.1); assumed 1:40 crown-apex contact, see model.py
    "contact.nominal_contact_angle_rad": (DEFAULT_NOMINAL_CONTACT_ANGLE_RAD, (ZERO_OK,)),
    "contact.axle_load_n": (-1.0, (ZERO_OK,)),  # default: from the masses
    "contact.friction_coefficient": (0.35, ()),
    "contact.flange_clearance_m": (0.008, ()),
    "contact.flange_stiffness_n_per_m": (1.823e7, (ZERO_OK,)),
}
_SENTINEL_KEYS = {
    "primary.height_m",
    "secondary.lateral_damper_height_m",
    "secondary.lateral_damper_semi_spacing_m",
    "secondary.yaw_damper_semi_spacing_m",
    "contact.axle_load_n",
}
VEHICLE_FILE = vehicle_file(_SCHEMA)
# one validator per parameter, for overrides (sweeps, sensitivity studies, -p vehicle keys)
_PARAMETER = {key: TypeAdapter(vehicle_parameter(*spec)[0]) for key, spec in _SCHEMA.items()}


@dataclass(frozen=True)
class Vehicle:
    """A validated vehicle: topology plus flat numeric parameters keyed by dotted name."""

    name: str
    topology: dict[str, Any]
    params: dict[str, float]
    source: str = ""
    description: str = ""
    notes: tuple[str, ...] = field(default_factory=tuple)

    def get(self, key: str) -> float:
        """Value of a numeric parameter (resolving defaults that depend on others)."""
        if key not in self.params:
            raise KeyError(f"unknown parameter {key!r}; known: {', '.join(self.params)}")
        return _resolved(self.params, key)

    def with_overrides(self, overrides: dict[str, float] | None) -> Vehicle:
        """A copy with dotted-key overrides applied and validated."""
        if not overrides:
            return self
        params = dict(self.params)
        for key, value in overrides.items():
            if key not in params:
                raise ValueError(
                    f"unknown parameter {key!r} (override for {self.name}); "
                    f"known: {', '.join(sorted(params))}"
                )
            params[key] = validate_value(_PARAMETER[key], value, key, f"override for {self.name}")
        return Vehicle(self.name, self.topology, params, self.source, self.description, self.notes)


def parameter_keys(vehicle: Vehicle | None = None) -> list[str]:
    """Numeric parameter keys (dotted) usable in overrides, sweeps and sensitivity studies."""
    if vehicle is None:
        return sorted(_SCHEMA)
    return sorted(vehicle.params)


def load_vehicle(name_or_path: str, overrides: dict[str, float] | None = None) -> Vehicle:
    """Load ``config/vehicles/NAME.yaml`` (or a path), validate, apply dotted overrides.

    Raises ValueError naming the key and file for a missing, negative or non-numeric value.
    """
    path = resolve_config("vehicles", name_or_path)
    data = _vehicle_mapping(path, seen=())
    return vehicle_from_dict(data, source=str(path)).with_overrides(overrides)


def _vehicle_mapping(path: Path | str, seen: tuple[str, ...]) -> dict[str, Any]:
    """A vehicle file's mapping, with ``extends: BASE`` resolved: the base vehicle's
    sections, updated key by key by this file's (e.g. the same car on tangent track)."""
    data = load_yaml(path, "vehicle")
    if not isinstance(data, dict) or "extends" not in data:
        return data
    base_name = data.pop("extends")
    base_path = resolve_config("vehicles", str(base_name))
    if str(base_path) in seen:
        raise ValueError(f"{path}: extends: {base_name!r} is circular")
    merged = _vehicle_mapping(base_path, (*seen, str(path)))
    for key, value in data.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged


def vehicle_from_dict(data: dict[str, Any], source: str = "<dict>") -> Vehicle:
    """A :class:`Vehicle` from a parsed YAML mapping (see :func:`load_vehicle`), validated
    by the schema (VEHICLE_FILE); ConfigError naming the file, key, value and rule."""
    section = validate_config(VEHICLE_FILE, data, source)
    topology = section.topology
    params: dict[str, float] = {}
    for group in sorted(topology.sections()):
        values = getattr(section, group).model_dump()
        params.update({f"{group}.{leaf}": float(v) for leaf, v in values.items()})
    return Vehicle(
        name=section.name or Path(source).stem,
        topology=topology.model_dump(),
        params={key: params[key] for key in _SCHEMA if key in params},
        source=source,
        description=section.description,
        notes=tuple(section.notes),
    )


def _resolved(p: dict[str, float], key: str) -> float:
    v = p[key]
    if key in _SENTINEL_KEYS and v < 0:
        if key == "primary.height_m":
            return p["wheelset.rolling_radius_m"]
        if key == "secondary.lateral_damper_height_m":
            return p["secondary.height_m"]
        if key in (
            "secondary.lateral_damper_semi_spacing_m",
            "secondary.yaw_damper_semi_spacing_m",
        ):
            return p["secondary.semi_lateral_spacing_m"]
    return v


# ------------------------------------------------------------------ builder
_WS_POS = {1: ["only"], 2: ["leading", "trailing"], 3: ["leading", "middle", "trailing"]}


def build_model(
    vehicle: Vehicle,
    mr_dampers: bool = False,
    mr_equivalent_damping_ns_per_m: float | None = None,
    mr_equivalent_stiffness_n_per_m: float = 0.0,
) -> LateralModel:
    """Assemble the :class:`LateralModel` of a vehicle on the rollers.

    ``mr_dampers=True`` removes the passive secondary lateral dampers and exposes force
    inputs at the same attachment points (names ``front_bogie_left``, ``front_bogie_right``,
    ``rear_bogie_left``, ``rear_bogie_right``). ``mr_equivalent_damping_ns_per_m`` (implies
    MR dampers) adds c_eq·DᵀD to C for linear analysis of an equivalent viscous MR damper;
    ``mr_equivalent_stiffness_n_per_m`` adds k_eq·DᵀD to K, the in-phase part of the
    damper's describing function, at the damper's own attachment points.

    One assembler per stage, in this order (the order of the elements fixes the order of
    the matrix sums, so it is kept): bodies, primary suspension, secondary suspension,
    contacts.
    """
    if mr_equivalent_damping_ns_per_m is not None or mr_equivalent_stiffness_n_per_m:
        mr_dampers = True
        _check_equivalent_damper(mr_equivalent_damping_ns_per_m, mr_equivalent_stiffness_n_per_m)
    P = vehicle.params

    def g(key: str) -> float:
        return _resolved(P, key)

    topo = vehicle.topology
    carbody = "carbody" if topo["carbody"] else None
    bodies = [_carbody_body(g, topo)] if carbody else []
    frames, groups, ws_layout = _bogie_frames(g, vehicle)
    bodies += frames
    ws_bodies = _wheelset_bodies(g, topo, ws_layout)
    bodies += ws_bodies
    ws_names = [b.name for b in ws_bodies]
    elements = _primary_suspension(g, ws_names, ws_layout)
    maxwell: list[MaxwellElement] = []
    dampers: list[DamperInput] = []
    if topo["bogies"] > 0:
        _secondary_suspension(g, groups, carbody, mr_dampers, elements, maxwell, dampers)
    return LateralModel(
        bodies=tuple(bodies),
        elements=tuple(elements),
        maxwell_elements=tuple(maxwell),
        contacts=_contacts(g, ws_names, topo["bogies"], carbody),
        dampers=tuple(dampers),
        name=vehicle.name,
        equivalent_damper_damping_ns_per_m=float(mr_equivalent_damping_ns_per_m or 0.0),
        equivalent_damper_stiffness_n_per_m=float(mr_equivalent_stiffness_n_per_m),
    )


def _check_equivalent_damper(damping_ns_per_m: float | None, stiffness_n_per_m: float) -> None:
    c_eq, k_eq = damping_ns_per_m or 0.0, stiffness_n_per_m
    if not math.isfinite(c_eq) or c_eq < 0:
        raise ValueError(f"mr_equivalent_damping_ns_per_m must be finite and >= 0, got {c_eq!r}")
    if not math.isfinite(k_eq):  # may be < 0: the damper's inertia term m0 acts as -m0 w^2
        raise ValueError(f"mr_equivalent_stiffness_n_per_m must be finite, got {k_eq!r}")


def _carbody_body(g, topo: dict) -> Body:
    return Body(
        "carbody",
        "carbody",
        "carbody",
        0.0,
        g("carbody.cog_height_m"),
        g("carbody.mass_kg"),
        g("carbody.roll_inertia_kgm2"),
        g("carbody.yaw_inertia_kgm2"),
        tuple(d for d in DOF_KINDS if d in topo["carbody_dofs"]),
    )


def _bogie_frames(g, vehicle: Vehicle) -> tuple[list[Body], list, list]:
    """The bogie frames, the wheelset groups (frame name or None, frame x, label) and
    the wheelset layout (frame, x, label), front to rear."""
    topo = vehicle.topology
    nb = topo["bogies"]
    if nb == 0:
        nw = topo["wheelsets"]
        s = g("wheelset.spacing_m")
        xs = [(0.5 * (nw - 1) - i) * s for i in range(nw)]
        layout = [
            (None, x, f"wheelset {i + 1}" if nw > 1 else "wheelset") for i, x in enumerate(xs)
        ]
        return [], [(None, 0.0, "")], layout
    lb = g("bogie.semi_spacing_m")
    a = g("bogie.semi_wheelbase_m")
    bogie_names = ["front_bogie", "rear_bogie"][:nb] if nb == 2 else ["bogie"]
    bogie_x = [lb, -lb] if nb == 2 else [0.0]
    npb = topo["wheelsets_per_bogie"]
    if npb not in _WS_POS:
        raise ValueError(f"{vehicle.source}: topology.wheelsets_per_bogie must be 1, 2 or 3")
    frames, groups, layout = [], [], []
    for bname, bx in zip(bogie_names, bogie_x, strict=True):
        blabel = bname.replace("_", " ") + " frame"
        frames.append(
            Body(
                bname,
                "bogie",
                blabel,
                bx,
                g("bogie.cog_height_m"),
                g("bogie.mass_kg"),
                g("bogie.roll_inertia_kgm2"),
                g("bogie.yaw_inertia_kgm2"),
                tuple(d for d in DOF_KINDS if d in topo["bogie_dofs"]),
            )
        )
        offs = [(0.5 * (npb - 1) - i) * (2 * a / max(npb - 1, 1)) for i in range(npb)]
        if npb == 1:
            offs = [0.0]
        for pos, off in zip(_WS_POS[npb], offs, strict=True):
            layout.append((bname, bx + off, f"{bname.replace('_', ' ')} {pos} wheelset"))
        groups.append((bname, bx, blabel))
    return frames, groups, layout


def _wheelset_bodies(g, topo: dict, ws_layout: list) -> list[Body]:
    return [
        Body(
            f"wheelset_{i + 1}",
            "wheelset",
            label,
            x,
            g("wheelset.rolling_radius_m"),
            g("wheelset.mass_kg"),
            1.0,  # wheelset roll is not a DOF
            g("wheelset.yaw_inertia_kgm2"),
            tuple(topo["wheelset_dofs"]),
        )
        for i, (_frame, x, label) in enumerate(ws_layout)
    ]


def _primary_suspension(g, ws_names: list[str], ws_layout: list) -> list[SuspensionElement]:
    """Per axle box, left and right: springs and dampers in x, y, z; the yaw spring."""
    elements = []
    dp = g("primary.semi_lateral_spacing_m")
    zp = g("primary.height_m")
    for name, (frame, x, _label) in zip(ws_names, ws_layout, strict=True):
        for side, ys in (("left", dp), ("right", -dp)):
            pt = (x, ys, zp)
            for d, k, c in (
                (
                    "x",
                    "primary.longitudinal_stiffness_n_per_m",
                    "primary.longitudinal_damping_ns_per_m",
                ),
                ("y", "primary.lateral_stiffness_n_per_m", "primary.lateral_damping_ns_per_m"),
                ("z", "primary.vertical_stiffness_n_per_m", "primary.vertical_damping_ns_per_m"),
            ):
                if g(k) or g(c):
                    elements.append(
                        SuspensionElement(
                            f"primary_{d}_{name}_{side}", name, frame, pt, d, g(k), g(c), "primary"
                        )
                    )
        if g("primary.yaw_stiffness_nm_per_rad"):
            elements.append(
                SuspensionElement(
                    f"primary_yaw_{name}",
                    name,
                    frame,
                    (x, 0.0, zp),
                    "yaw",
                    g("primary.yaw_stiffness_nm_per_rad"),
                    0.0,
                    "primary",
                )
            )
    return elements


def _secondary_suspension(g, groups, carbody, mr_dampers, elements, maxwell, dampers) -> None:
    """Per bogie side: the air springs, the lateral damper (or the MR damper's force input),
    the yaw damper (a dashpot, or a Maxwell element with its series stiffness); per bogie
    the anti-roll bar. Appends to ``elements``, ``maxwell`` and ``dampers`` in that order."""
    ds = g("secondary.semi_lateral_spacing_m")
    zs = g("secondary.height_m")
    for bname, bx, _blabel in groups:
        for side, sgn in (("left", 1.0), ("right", -1.0)):
            elements += _secondary_springs(g, bname, carbody, (bx, sgn * ds, zs), side)
            dpt = (bx, sgn * g("secondary.lateral_damper_semi_spacing_m"),
                   g("secondary.lateral_damper_height_m"))  # fmt: skip
            c_lat = g("secondary.lateral_damping_ns_per_m")
            if mr_dampers:
                dampers.append(DamperInput(f"{bname}_{side}", bname, carbody, dpt))
            elif c_lat:
                elements.append(
                    SuspensionElement(
                        f"secondary_lateral_damper_{bname}_{side}",
                        bname,
                        carbody,
                        dpt,
                        "y",
                        0.0,
                        c_lat,
                        "secondary_lateral_damper",
                    )
                )
            ypt = (bx, sgn * g("secondary.yaw_damper_semi_spacing_m"), zs)
            _yaw_damper(g, f"yaw_damper_{bname}_{side}", bname, carbody, ypt, elements, maxwell)
        if g("secondary.anti_roll_stiffness_nm_per_rad"):
            elements.append(
                SuspensionElement(
                    f"anti_roll_bar_{bname}",
                    bname,
                    carbody,
                    (bx, 0.0, zs),
                    "roll",
                    g("secondary.anti_roll_stiffness_nm_per_rad"),
                    0.0,
                    "secondary",
                )
            )


def _secondary_springs(g, bname, carbody, pt, side) -> list[SuspensionElement]:
    out = []
    for d, k, c in (
        (
            "x",
            "secondary.longitudinal_stiffness_n_per_m",
            "secondary.longitudinal_damping_ns_per_m",
        ),
        ("y", "secondary.lateral_stiffness_n_per_m", None),
        ("z", "secondary.vertical_stiffness_n_per_m", "secondary.vertical_damping_ns_per_m"),
    ):
        cv = g(c) if c else 0.0
        if g(k) or cv:
            out.append(
                SuspensionElement(
                    f"secondary_{d}_{bname}_{side}", bname, carbody, pt, d, g(k), cv, "secondary"
                )
            )
    return out


def _yaw_damper(g, name, bname, carbody, pt, elements, maxwell) -> None:
    """A yaw damper: a dashpot when its series stiffness is infinite, else a Maxwell element."""
    cyd = g("secondary.yaw_damper_damping_ns_per_m")
    if not cyd:
        return
    kyd = g("secondary.yaw_damper_series_stiffness_n_per_m")
    if math.isinf(kyd):
        elements.append(SuspensionElement(name, bname, carbody, pt, "x", 0.0, cyd, "yaw_damper"))
    else:
        maxwell.append(MaxwellElement(name, bname, carbody, pt, "x", kyd, cyd))


def _contacts(g, ws_names: list[str], n_bogies: int, carbody) -> tuple[ContactElement, ...]:
    """One wheel-roller contact per wheelset; a negative axle load means "from the masses"."""
    axle_load = g("contact.axle_load_n")
    if axle_load < 0:
        total = g("wheelset.mass_kg") * len(ws_names)
        if n_bogies:
            total += g("bogie.mass_kg") * n_bogies
        if carbody:
            total += g("carbody.mass_kg")
        axle_load = total * GRAVITY_MPS2 / len(ws_names)
    return tuple(
        ContactElement(
            wheelset=name,
            conicity=g("contact.conicity"),
            rolling_radius_m=g("wheelset.rolling_radius_m"),
            semi_contact_distance_m=g("wheelset.semi_contact_distance_m"),
            longitudinal_creep_n=g("contact.longitudinal_creep_n"),
            lateral_creep_n=g("contact.lateral_creep_n"),
            spin_creep_nm=g("contact.spin_creep_nm"),
            roller_radius_m=g("contact.roller_radius_m"),
            axle_load_n=axle_load,
            gravitational_stiffness_factor=g("contact.gravitational_stiffness_factor"),
            nominal_contact_angle_rad=g("contact.nominal_contact_angle_rad"),
        )
        for name in ws_names
    )
