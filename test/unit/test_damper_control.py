"""Semi-active control laws (seed 000 Eq. 6.4-6.6): truth tables, dissipativity, modes."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from damper_ctrl.core.control_laws import (
    STRATEGIES,
    SemiActiveController,
    damper_absolute_accelerations,
    dissipative_clip,
)
from damper_ctrl.core.mr_damper import load_damper, quasi_static_force

RAIL = load_damper("railway_secondary_lateral")
IMAX = 1.5
C = 150e3


def ctrl(strategy="hybrid", variant="on_off", **kw) -> SemiActiveController:
    args = dict(
        strategy=strategy,
        variant=variant,
        skyhook_damping_ns_per_m=C,
        groundhook_damping_ns_per_m=C,
        max_current_a=IMAX,
        damper=RAIL,
    )
    args.update(kw)
    return SemiActiveController(**args)


SIGNS = list(itertools.product([1.0, -1.0], repeat=2))


@pytest.mark.parametrize("variant", ["on_off", "continuous"])
@pytest.mark.parametrize(("s_abs", "s_rel"), SIGNS)
def test_skyhook_truth_table(variant, s_abs, s_rel):
    """Skyhook is on iff v_c * v_rel > 0 (carbody moving the way the stroke opens)."""
    c = ctrl("skyhook", variant)
    v_c = np.full(4, 0.05 * s_abs)
    v_rel = np.full(4, 0.05 * s_rel)
    cur = c.current_from_velocities(v_c, np.zeros(4), v_rel)
    on = s_abs * s_rel > 0
    if variant == "on_off":
        assert np.all(cur == (IMAX if on else 0.0))
    else:
        assert np.all(cur > 0) if on else np.all(cur == 0)


@pytest.mark.parametrize("variant", ["on_off", "continuous"])
@pytest.mark.parametrize(("s_abs", "s_rel"), SIGNS)
def test_groundhook_truth_table(variant, s_abs, s_rel):
    """Groundhook (F = -c_g v_b) is on iff v_b * v_rel < 0."""
    c = ctrl("groundhook", variant)
    v_b = np.full(4, 0.05 * s_abs)
    v_rel = np.full(4, 0.05 * s_rel)
    cur = c.current_from_velocities(np.zeros(4), v_b, v_rel)
    on = s_abs * s_rel < 0
    if variant == "on_off":
        assert np.all(cur == (IMAX if on else 0.0))
    else:
        assert np.all(cur > 0) if on else np.all(cur == 0)


# hybrid, alpha = 0.2, equal gains, |v_c| = |v_b| = 0.05: F = c (0.2 v_c - 0.8 v_b),
# so the bogie term decides the sign; worked out by hand (seed 000 Eq. 6.6):
HYBRID_TABLE = [
    # s_c, s_b, s_rel, on
    (+1, +1, +1, False),  # F = c*0.05*(0.2-0.8) < 0, v_rel > 0
    (+1, +1, -1, True),
    (+1, -1, +1, True),  # F = c*0.05*(0.2+0.8) > 0
    (+1, -1, -1, False),
    (-1, +1, +1, False),  # F = c*0.05*(-0.2-0.8) < 0
    (-1, +1, -1, True),
    (-1, -1, +1, True),  # F = c*0.05*(-0.2+0.8) > 0
    (-1, -1, -1, False),
]


@pytest.mark.parametrize("variant", ["on_off", "continuous"])
@pytest.mark.parametrize(("s_c", "s_b", "s_rel", "on"), HYBRID_TABLE)
def test_hybrid_truth_table(variant, s_c, s_b, s_rel, on):
    c = ctrl("hybrid", variant, alpha=0.2)
    cur = c.current_from_velocities(
        np.full(4, 0.05 * s_c), np.full(4, 0.05 * s_b), np.full(4, 0.05 * s_rel)
    )
    assert np.all(cur > 0) if on else np.all(cur == 0)
    if on and variant == "on_off":
        assert np.all(cur == IMAX)


def test_hybrid_alpha_limits_reduce_to_sky_and_ground():
    rng = np.random.default_rng(3)
    v_c, v_b, v_r = rng.normal(0, 0.05, (3, 4))
    for alpha, pure in ((1.0, "skyhook"), (0.0, "groundhook")):
        for variant in ("on_off", "continuous"):
            h = ctrl("hybrid", variant, alpha=alpha).current_from_velocities(v_c, v_b, v_r)
            p = ctrl(pure, variant).current_from_velocities(v_c, v_b, v_r)
            assert np.array_equal(h, p)


def test_continuous_current_reproduces_demand_through_damper_map():
    """Inside the damper's range, the quasi-static force at the command equals the demand."""
    c = ctrl("skyhook", "continuous", skyhook_damping_ns_per_m=60e3)
    v_c = np.array([0.05, 0.08, 0.1, 0.12])
    v_rel = np.array([0.1, 0.1, 0.2, 0.3])
    cur = c.current_from_velocities(v_c, np.zeros(4), v_rel)
    demand = 60e3 * v_c
    inside = (cur > 0) & (cur < IMAX)
    assert inside.any()
    achieved = quasi_static_force(RAIL, v_rel[inside], cur[inside])
    assert np.allclose(achieved, demand[inside], rtol=5e-3)


@settings(max_examples=300, deadline=None)
@given(
    v=st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=12, max_size=12),
    strategy=st.sampled_from(["skyhook", "groundhook", "hybrid"]),
    variant=st.sampled_from(["on_off", "continuous"]),
    alpha=st.floats(0.0, 1.0),
    c_sky=st.floats(0.0, 1e6),
    c_gnd=st.floats(0.0, 1e6),
)
def test_demand_is_dissipative_and_current_in_range(v, strategy, variant, alpha, c_sky, c_gnd):
    c = ctrl(
        strategy,
        variant,
        alpha=alpha,
        skyhook_damping_ns_per_m=c_sky,
        groundhook_damping_ns_per_m=c_gnd,
    )
    v_c, v_b, v_rel = np.array(v).reshape(3, 4)
    f = c.demand(v_c, v_b, v_rel)
    assert np.all(f * v_rel >= 0.0)
    cur = c.current_from_velocities(v_c, v_b, v_rel)
    assert np.all(np.isfinite(cur)) and np.all((cur >= 0.0) & (cur <= IMAX))
    assert np.all(cur[f == 0.0] == 0.0)  # not dissipative -> minimum current


def test_dissipative_clip():
    f = dissipative_clip(np.array([1.0, 1.0, -1.0, -1.0, 1.0]), np.array([1, -1, 1, -1, 0.0]))
    assert np.array_equal(f, [1.0, 0.0, 0.0, -1.0, 0.0])


def test_comparison_modes():
    v = np.full(4, 0.1)
    assert np.all(ctrl("passive_off").current_from_velocities(v, v, v) == 0.0)
    assert np.all(ctrl("passive_on").current_from_velocities(v, v, v) == 1.0)  # seed 000 §6.5
    c = ctrl("constant", constant_current_a=0.8)
    assert np.all(c.current_from_velocities(v, v, -v) == 0.8)


def test_settable_while_running_and_validated():
    c = ctrl("hybrid")
    v_c, v_b, v_r = np.full(4, 0.05), np.full(4, 0.05), np.full(4, 0.05)
    assert np.all(c.current_from_velocities(v_c, v_b, v_r) == 0)  # groundhook-dominated: off
    c.alpha = 1.0
    assert np.all(c.current_from_velocities(v_c, v_b, v_r) == IMAX)
    c.strategy = "passive_on"
    assert np.all(c.current_from_velocities(v_c, v_b, v_r) == 1.0)
    for key, bad in (("strategy", "bogus"), ("alpha", 1.5), ("alpha", float("nan"))):
        with pytest.raises(ValueError, match=key):
            setattr(c, key, bad)
    with pytest.raises(ValueError, match="constant_current_a"):
        c.constant_current_a = 2.0
    with pytest.raises(ValueError, match="max_current_a"):
        ctrl(max_current_a=3.0)
    assert set(STRATEGIES) >= {"skyhook", "groundhook", "hybrid", "passive_off", "passive_on"}


def test_sensor_layout_maps_bogies_and_carbody():
    bogie = np.array([1.0, 3.0, 10.0, 30.0])  # front bogie [front, rear], rear bogie
    carbody = np.array([0.1, 0.2, 0.3])  # front, centre, rear
    a_c, a_b = damper_absolute_accelerations(bogie, carbody)
    assert np.array_equal(a_b, [2.0, 2.0, 20.0, 20.0])
    assert np.array_equal(a_c, [0.1, 0.1, 0.3, 0.3])
    with pytest.raises(ValueError, match="length"):
        damper_absolute_accelerations(bogie[:3], carbody)


def test_update_end_to_end_and_deterministic():
    """Carbody swaying at 1 Hz, bogies still, stroke = carbody motion: skyhook is on
    when the estimated carbody velocity and the stroke rate agree (after settling)."""
    T = 1e-3
    w = 2 * np.pi * 1.0
    runs = []
    for _ in range(2):
        c = ctrl("skyhook", "on_off")
        out = []
        for k in range(8000):
            t = k * T
            a = -0.01 * w * w * np.sin(w * t)  # carbody y = 0.01 sin(w t)
            rate = np.full(4, 0.01 * w * np.cos(w * t))
            out.append(c.update(np.zeros(4), np.array([a, a, a]), rate))
        runs.append(np.array(out))
    assert np.array_equal(runs[0], runs[1])
    late = runs[0][5000:]
    # carbody velocity == stroke rate here, so skyhook is on nearly always
    assert np.mean(late == IMAX) > 0.95
    c = ctrl()
    assert np.all(c.update(np.zeros(4), np.array([np.nan, 0, 0]), np.zeros(4)) == 0)
    assert c.rejected_count == 1
    with pytest.raises(ValueError, match="damper_stroke_rate"):
        c.update(np.zeros(4), np.zeros(3), np.zeros(3))


def test_controller_current_cap_below_damper_rating():
    c = ctrl("skyhook", "continuous", max_current_a=1.0, skyhook_damping_ns_per_m=1e6)
    cur = c.current_from_velocities(np.full(4, 0.2), np.zeros(4), np.full(4, 0.1))
    assert np.all(cur == 1.0)
    c.variant = "on_off"
    assert np.all(c.current_from_velocities(np.full(4, 0.2), np.zeros(4), np.full(4, 0.1)) == 1.0)
