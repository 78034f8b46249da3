"""Issue 14: the seed 000 study's inputs and its four reporting defects.

Each defect test fails on the code before the fix (f5fd2bd): overrides ignored by the
linear models and the sweep, k_eq at the air spring, the summary without k_eq; the
unstable-window test lives in test_metrics.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from rig_cli.demo import study_inputs
from rig_sim.core.vehicle import build_model, load_vehicle
from rig_studies.bifurcation import _model, damper_describing_function
from rig_studies.random_track import jump_critical_speed
from rig_studies.scenario import scenario_from_dict
from rig_studies.seed000_evidence import (
    damper_card,
    fig25_check,
    lockup_sweep,
    lockup_threshold,
    provenance,
)


def _scenario(**extra):
    data = {
        "vehicle": "sun2013_15dof",
        "speeds_kmh": [200],
        "currents_a": [0.0],
        "bifurcation": {"speeds_kmh": [300, 200]},
        "linear": {"amplitudes_m": [0.002], "frequency_hz": 4.9},
        "random_track": {"speeds_kmh": [200, 210], "seeds": [1, 2, 3]},
    }
    data.update(extra)
    return scenario_from_dict(data)


def test_scenario_damper_override_reaches_sweep_and_linear_models():
    stiff = {"current_driver": {"damper": "railway_secondary_lateral_stiff"}}
    bif, track, lin = study_inputs(_scenario(overrides=stiff))
    assert lin["damper"] == "railway_secondary_lateral_stiff"
    assert bif.overrides["current_driver"]["damper"] == "railway_secondary_lateral_stiff"
    assert track.overrides["current_driver"]["damper"] == "railway_secondary_lateral_stiff"
    _, _, default = study_inputs(_scenario())
    assert default["damper"] == "railway_secondary_lateral"


def test_describing_function_stiffness_acts_at_the_damper():
    """K gains k·DᵀD with D the damper's own row, not the air spring's."""
    k = 0.3e6
    base = build_model(load_vehicle("sun2013_15dof"), mr_equivalent_damping_ns_per_m=10e3)
    with_k = _model("sun2013_15dof", 10e3, k)
    D = base._static["D"]
    dK = with_k.suspension_stiffness() - base.suspension_stiffness()
    np.testing.assert_allclose(dK, k * D.T @ D, atol=1e-6 * k)
    # the air spring's row differs in roll (heights 0.95 vs 0.7 m): the old placement
    # (k added to secondary.lateral_stiffness) would not give this matrix
    veh = load_vehicle("sun2013_15dof")
    key = "secondary.lateral_stiffness_n_per_m"
    old = build_model(veh.with_overrides({key: veh.get(key) + k}), mr_dampers=True)
    assert np.abs(old.suspension_stiffness() - base.suspension_stiffness() - dK).max() > 1e3


def test_lockup_threshold_of_a_parallel_spring():
    """Issue 14's measurement on high_speed_train (c = 15 kN·s/m): 831 -> 891 -> 123 km/h
    at k = 0 / 0.5 / 1 MN/m per damper: the threshold lies between 0.5 and 1 MN/m. (852 at
    k = 0 with the roller-rig contact terms of docs/physics.md §3.1, 831 before them.)"""
    sweep = lockup_sweep("high_speed_train", 15e3, (0.0, 0.5e6, 1.0e6))
    assert sweep[0][1] == pytest.approx(852, abs=3)
    assert sweep[1][1] is None or sweep[1][1] > sweep[0][1]  # None: stable to 900 km/h
    assert sweep[2][1] < 200 and "carbody" in sweep[2][2]
    assert lockup_threshold(sweep) == (0.5e6, 1.0e6)


def test_grounded_damper_spans_seed002_csy_range_below_lockup():
    """c_eq at hunting strokes within seed 002 Table 2's 10-60 kN·s/m (+15 % for the yield
    share at 1 mm), pre-yield stiffness below the sun2013_15dof lock-up threshold."""
    card = damper_card("railway_secondary_lateral", (0.0, 1.0, 1.5), (0.001, 0.005), (4.9,))
    c_eq = {(r.current_a, x): c for r in card for x, _, _, c in r.describing}
    assert 9e3 <= c_eq[0.0, 0.005] <= 12e3 and 9e3 <= c_eq[0.0, 0.001] <= 12e3
    assert 40e3 <= c_eq[1.0, 0.005] <= 60e3
    assert max(c_eq.values()) <= 1.15 * 60e3
    lock = lockup_threshold(lockup_sweep("sun2013_15dof", c_eq[0.0, 0.001]))
    assert lock is not None
    assert all(r.pre_yield_stiffness_n_per_m < lock[1] for r in card)
    k_stiff, _ = damper_describing_function(1.0, 0.002, 4.9, "railway_secondary_lateral_stiff")
    assert k_stiff > lock[1]  # the withdrawn set locks the suspension


def test_jump_criterion_on_synthetic_sweeps():
    v = np.arange(150.0, 260.0, 10.0)
    s = np.where(v >= 210, 7e-3, 1.5e-3) + 1e-5 * (v - 150)
    clearance = 8e-3
    assert jump_critical_speed(v, s, clearance) == (210.0, "", False)
    assert jump_critical_speed(v, np.full(v.size, 1.5e-3), clearance) == (None, ">", False)
    # already hunting at the lowest speed (seed 5 of the first full run: 3.8 -> 7.4 mm)
    assert jump_critical_speed(v, np.linspace(4e-3, 7.4e-3, v.size), clearance) == (
        150.0,
        "<=",
        False,
    )
    s2 = s.copy()
    s2[-2] = 1.5e-3  # stable again above the jump: flagged
    assert jump_critical_speed(v, s2, clearance)[2] is True


def test_fig25_check_reads_the_lowest_unstable_speed():
    def row(speed, current, rms, en):
        return {"speed_kmh": speed, "strategy": "constant", "current_a": current,
                "hunting": True, "rms_bogie_accel_mps2": rms,
                "en14363_max_rms_mps2": en, "en14363_limit_mps2": 5.48}  # fmt: skip

    rows = [
        row(200, 0.0, 3.0, 2.9),  # hunting flag set by the forced response, EN 14363 passes
        row(200, 1.5, 3.5, 2.0),
        row(240, 0.0, 10.0, 5.8),
        row(240, 0.5, 9.0, 4.7),
        row(240, 1.5, 8.0, 4.6),
        row(350, 0.0, 20.0, 18.0),
        row(350, 1.5, 30.0, 12.0),
    ]
    check = fig25_check(rows)
    assert check.verdict == "PASS" and "240 km/h" in check.evidence
    assert "stable (EN 14363) from 0.5 A" in check.evidence
    rows[4]["rms_bogie_accel_mps2"] = 12.0
    assert fig25_check(rows).verdict == "FAIL"
    nan = float("nan")  # too short for EN 14363: the hunting flag decides
    assert "200 km/h" in fig25_check([{**r, "en14363_max_rms_mps2": nan} for r in rows]).evidence


def test_every_number_of_the_demo_inputs_has_a_source_or_reason():
    for kind, name in (
        ("vehicles", "sun2013_15dof"),
        ("vehicles", "sun2013_15dof_track"),
        ("dampers", "railway_secondary_lateral"),
    ):
        missing = [p.key for p in provenance(kind, name) if p.tag == "MISSING"]
        assert missing == [], f"{kind}/{name}: {missing}"


def test_summary_prints_describing_function_beside_viscous():
    """Defect 3: the summary dropped k_eq (703 km/h viscous beside a nonlinear 100-152)."""
    from rig_studies.bifurcation import LinearModel
    from rig_studies.report import StudyResult
    from rig_studies.report_tables import critical_speed_lines

    on = ("passive_on", 1.0, 0.002, 4.9, 5e4)
    lin = [
        LinearModel(on[0], "viscous", *on[1:], 0.0, 700.0, "m", 5.0),
        LinearModel(on[0], "describing-function", *on[1:], 2e6, 123.0, "m", 2.0),
    ]
    study = StudyResult(campaign=None, linear=lin)
    text = "\n".join(critical_speed_lines(study))
    assert "700 (2 mm)" in text and "123 (2 mm)" in text


def test_failed_ordering_is_tested_against_each_mechanism(tmp_path):
    """A FAIL is re-run once per named mechanism (purely viscous damper; Kpx at seed 002
    Table 2's low end); the control files really change the damper and the vehicle."""
    from rig_studies.random_track import RandomTrackResult, RandomTrackSettings
    from rig_studies.seed000_evidence import _explain, _mechanisms, ordering_check

    settings = RandomTrackSettings(
        vehicle="sun2013_15dof_track",
        speeds_kmh=(200.0, 210.0),
        duration_s=1.0,
        tail_s=0.5,
        modes=("passive_off", "passive_on"),
    )
    track = RandomTrackResult(settings, [])
    failed = ordering_check("passive-on above passive-off", 220.0, 210.0, "medians",
                            pair=("passive_off", "passive_on"))  # fmt: skip
    assert failed.verdict == "FAIL"
    checks, control = _explain([failed], track, "railway_secondary_lateral", tmp_path,
                               {"max_workers": 1, "progress": False})  # fmt: skip
    assert len(control) == 2 and checks[0].verdict in ("FAIL", "FAIL-EXPLAINED")
    assert "control" in checks[0].evidence or "reverses" in checks[0].evidence
    mechanisms = dict(_mechanisms(track, "railway_secondary_lateral", tmp_path))
    (viscous, damper_over), (soft, vehicle_over) = mechanisms.items()
    from damper_ctrl.core.mr_damper import load_damper

    assert load_damper(damper_over["current_driver"]["damper"]).coefficients.alpha_n == (0.0,)
    kpx = load_vehicle(vehicle_over["rig_sim"]["vehicle"]).get(
        "primary.longitudinal_stiffness_n_per_m"
    )
    assert kpx == 10e6
    assert load_vehicle(vehicle_over["rig_sim"]["vehicle"]).get("contact.roller_radius_m") > 1e9
    # and the control runs really use them (the sweep's own vehicle must not win)
    from rig_studies.random_track import random_track_items
    from rig_studies.seed000_evidence import control_settings

    for over, node, key, value in (
        (vehicle_over, "rig_sim", "vehicle", vehicle_over["rig_sim"]["vehicle"]),
        (damper_over, "current_driver", "damper", damper_over["current_driver"]["damper"]),
    ):
        items = random_track_items(control_settings(track, ["passive_on"], over))
        assert {item[3][node][key] for item in items} == {value}
