"""Brute-force nonlinear critical speed and its linear counterpart on the default vehicle."""

from __future__ import annotations

import math

import pytest

from damper_ctrl.core.mr_damper import equivalent_viscous_damping, load_damper
from rig_studies.bifurcation import (
    BifurcationPoint,
    BifurcationResult,
    BifurcationSettings,
    bifurcation_diagram,
    bifurcation_items,
    damper_describing_function,
    damping_sweep,
    linear_models,
)


def _result(amplitudes_by_mode):
    speeds = (300.0, 200.0, 100.0)
    settings = BifurcationSettings(speeds_kmh=speeds, modes=tuple(amplitudes_by_mode))
    points = [
        BifurcationPoint(m, v, a, 2.0, 1.0, "wheelset_1", 1.0)
        for m, amps in amplitudes_by_mode.items()
        for v, a in zip(speeds, amps, strict=True)
    ]
    return BifurcationResult(settings, points)


def test_critical_speed_reading_and_bounds():
    r = _result(
        {
            "passive_off": [1e-4, 1e-4, 1e-4],
            "passive_on": [5e-3, 1.5e-3, 1e-4],
            "semi_active": [5e-3, 5e-3, 5e-3],
        }
    )
    assert r.describe("passive_off") == "> 300"
    assert r.critical_speed_kmh("passive_off") is None
    # 1.5 mm at 200, 0.1 mm at 100: 0.5 mm crossed 1/1.4 of the way down
    assert r.critical_speed_kmh("passive_on") == pytest.approx(200 - 100 * 1.0 / 1.4)
    assert r.describe("semi_active") == "< 100"


def test_items_use_a_fixed_disturbance_on_an_ideal_track():
    s = BifurcationSettings(speeds_kmh=(400.0, 200.0), duration_s=0.5, disturbance_m=0.004)
    items = bifurcation_items(s)
    assert len(items) == 6
    for _mode, speed, params, n, _tail in items:
        assert params["rig_sim"]["excitation"] == "none"
        assert params["rig_sim"]["initial_wheelset_lateral_m"] == 0.004
        assert params["rig_sim"]["nonlinear_contact"] is True
        assert params["rig_sim"]["speed_kmh"] == speed
        assert n == 500
    assert items[2][2]["damper_ctrl"]["strategy"] == "constant"
    assert items[2][2]["damper_ctrl"]["constant_current_a"] == 1.0
    assert items[4][2]["damper_ctrl"]["strategy"] == "hybrid"
    with pytest.raises(ValueError, match="unknown"):
        BifurcationSettings.from_mapping({"speed": [1]})


def test_describing_function_damping_matches_loop_area():
    params = load_damper("railway_secondary_lateral")
    for current in (0.0, 1.0):
        k, c = damper_describing_function(current, 0.005, 2.5)
        c_area = equivalent_viscous_damping(params, current, 0.005, 2.5)
        assert c == pytest.approx(c_area, rel=2e-3)
        assert k > 0
    # energised, the withdrawn set's pre-yield branch is a stiff spring, far above the
    # 0.133 MN/m air spring; the grounded set's stays below it
    k1, _ = damper_describing_function(1.0, 0.002, 2.5, "railway_secondary_lateral_stiff")
    assert k1 > 10 * 0.133e6
    assert damper_describing_function(1.0, 0.002, 2.5)[0] < 2 * 0.133e6


def test_linear_models_passive_off_limited_by_bogie_hunting_far_above_350():
    models = linear_models(amplitudes_m=(0.005,))
    off = [m for m in models if m.mode == "passive_off"]
    assert {m.kind for m in off} == {"viscous", "describing-function"}
    for m in off:
        assert m.critical_kmh is not None and m.critical_kmh > 600
        assert "bogie" in m.limiting_mode


def test_too_much_secondary_lateral_damping_destabilises_the_carbody():
    """The mode analysis behind the Fig. 25 finding: an optimum exists."""
    sweep = {c: (v, mode) for c, v, mode in damping_sweep(c_values_ns_per_m=(15e3, 60e3, 330e3))}
    v15, m15 = sweep[15e3]
    assert v15 is not None and "bogie" in m15
    assert sweep[60e3][0] is None or sweep[60e3][0] > v15  # better than the light damper
    v330, m330 = sweep[330e3]
    assert v330 is not None and v330 < 350 and "carbody" in m330


STIFF = {"current_driver": {"damper": "railway_secondary_lateral_stiff"}}


def test_small_diagram_runs_and_passive_on_hunts_at_300():
    """Control run of the lock-up mechanism: with the withdrawn stiff damper, passive-on
    hunts at 300 km/h on high_speed_train while passive-off does not."""
    s = BifurcationSettings(
        speeds_kmh=(300.0,),
        duration_s=1.5,
        tail_s=0.5,
        modes=("passive_off", "passive_on"),
        overrides=STIFF,
    )
    r = bifurcation_diagram(s, max_workers=2, progress=False)
    amp = {p.mode: p.amplitude_m for p in r.points}
    assert amp["passive_off"] < 0.5e-3
    assert amp["passive_on"] > 2e-3
    assert all(math.isfinite(p.frequency_hz) for p in r.points)


@pytest.mark.slow
def test_full_sweep_ordering_on_default_vehicle():
    """With the withdrawn stiff damper: passive-off above the 600 km/h limit, passive-on and
    semi-active far lower (the reversed ordering its pre-yield spring causes)."""
    s = BifurcationSettings(
        speeds_kmh=(600, 450, 300, 200, 150, 120, 90), duration_s=5.0, overrides=STIFF
    )
    r = bifurcation_diagram(s, progress=False)
    assert r.describe("passive_off") == "> 600"
    on = r.critical_speed_kmh("passive_on")
    semi = r.critical_speed_kmh("semi_active")
    assert on is not None and 90 < on < 300
    assert semi is None or semi < 300
