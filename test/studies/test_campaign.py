"""Campaign runner: scenario parsing, the generic parallel map, determinism across executors."""

from __future__ import annotations

import math

import pytest

from rig_loop.composition import NODES
from rig_studies.campaign import comparable, expand, run_campaign, static_wheel_load_n, write_table
from rig_studies.executors import execute
from rig_studies.scenario import Scenario, excitation_with_seed, scenario_from_dict

TINY = {
    "name": "tiny",
    "speeds_kmh": [300],
    "currents_a": [0.0, 1.5],
    "controllers": [{"label": "semi-active", "strategy": "hybrid"}],
    "excitation": "random_german_low",
    "seeds": [1, 2],
    "duration_s": 0.6,
    "discard_s": 0.1,
    "tail_s": 0.3,
    "initial_wheelset_lateral_m": 0.003,
}


def _square_plus(x):
    return x * x + 1


def _boom(x):
    if x == 3:
        raise RuntimeError("run 3 failed")
    return x


def test_execute_preserves_order_and_matches_serial():
    items = list(range(9, -1, -1))
    serial = execute(_square_plus, items, max_workers=1, progress=False)
    pooled = execute(_square_plus, items, max_workers=2, progress=False)
    assert serial == pooled == [x * x + 1 for x in items]
    assert execute(_square_plus, [], progress=False) == []


def test_execute_reraises_a_failed_run():
    with pytest.raises(RuntimeError, match="run 3 failed"):
        execute(_boom, range(6), max_workers=2, progress=False)


def test_scenario_expansion_and_validation():
    sc = scenario_from_dict(TINY)
    runs = expand(sc)
    assert len(runs) == 1 * 3 * 2
    assert [r.run_id for r in runs] == list(range(6))
    assert [(r.controller.label, r.seed) for r in runs[:3]] == [
        ("0 A", 1),
        ("0 A", 2),
        ("1.5 A", 1),
    ]
    first = runs[0].parameters
    assert first["rig_sim"]["speed_kmh"] == 300.0
    assert first["damper_ctrl"]["strategy"] == "constant"
    assert first["damper_ctrl"]["constant_current_a"] == 0.0
    assert runs[4].parameters["damper_ctrl"]["strategy"] == "hybrid"
    assert runs[0].n_steps == 600
    # the random seed reaches the excitation spec
    assert "seed: 1" in first["rig_sim"]["excitation"]
    assert "seed: 2" in runs[1].parameters["rig_sim"]["excitation"]
    with pytest.raises(ValueError, match="unknown key"):
        scenario_from_dict({**TINY, "speed": 3})
    with pytest.raises(ValueError, match="strategy"):
        scenario_from_dict({**TINY, "controllers": [{"strategy": "magic"}]})
    with pytest.raises(ValueError, match="needs current_a"):
        scenario_from_dict({**TINY, "controllers": [{"strategy": "constant"}]})
    with pytest.raises(ValueError, match="distinct"):
        scenario_from_dict({**TINY, "controllers": [{"strategy": "constant", "current_a": 0}]})


def test_excitation_seed_only_touches_random_specs():
    assert excitation_with_seed("none", 5) == "none"
    text = excitation_with_seed("random_german_low", 7)
    assert text.startswith("{") and "seed: 7" in text
    assert excitation_with_seed("sinusoidal_3mm_20m", 7) == "sinusoidal_3mm_20m"


def test_static_wheel_load_from_vehicle_masses():
    from rig_sim.core.vehicle import load_vehicle

    v = load_vehicle("high_speed_train")
    expected = (35940 + 2 * 2200 + 4 * 1520) * 9.80665 / 8
    assert math.isclose(static_wheel_load_n(v), expected, rel_tol=1e-12)


def test_same_scenario_same_table_pool_and_serial(tmp_path):
    sc = scenario_from_dict({**TINY, "seeds": [1]})
    serial = run_campaign(sc, max_workers=1, progress=False)
    pooled = run_campaign(sc, max_workers=2, progress=False)
    assert comparable(serial.rows) == comparable(pooled.rows)
    assert len(serial.rows) == 3
    # the seed changes the excitation, hence the result
    other = run_campaign(scenario_from_dict({**TINY, "seeds": [2]}), max_workers=2, progress=False)
    assert comparable(other.rows) != comparable(serial.rows)
    paths = write_table(serial.rows, tmp_path / "results")
    assert paths[0].read_text().count("\n") == 1 + len(serial.rows)


@pytest.mark.slow
def test_same_scenario_same_table_on_dask_local_cluster():
    """Slow only for the cluster's start-up (spawned workers importing the stack)."""
    distributed = pytest.importorskip("dask.distributed")
    sc = scenario_from_dict({**TINY, "seeds": [1], "currents_a": [1.5]})
    pooled = run_campaign(sc, max_workers=2, progress=False)
    with distributed.LocalCluster(
        host="127.0.0.1", n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    ) as cluster:
        on_dask = run_campaign(sc, scheduler=cluster.scheduler_address, progress=False)
    assert on_dask.executor.startswith("dask tcp://127.0.0.1")
    assert comparable(on_dask.rows) == comparable(pooled.rows)


def test_metrics_columns_are_sane():
    sc = scenario_from_dict({**TINY, "seeds": [1], "currents_a": [0.0], "controllers": []})
    row = run_campaign(sc, max_workers=1, progress=False).rows[0]
    for key in (
        "rms_bogie_accel_mps2",
        "sperling_lateral",
        "nadal_max_y_over_q",
        "limit_cycle_amplitude_m",
        "limit_cycle_frequency_hz",
    ):
        assert math.isfinite(row[key]) and row[key] >= 0, key
    assert math.isclose(row["rms_bogie_accel_g"] * 9.80665, row["rms_bogie_accel_mps2"])
    assert row["en14363_limit_mps2"] == pytest.approx((12 - (2200 + 2 * 1520) / 5000) / 2)
    # 0.5 s after the discard at 300 km/h = 42 m: shorter than EN 14363's 100 m window
    assert math.isnan(row["en14363_max_rms_mps2"])
    assert row["mean_coil_current_a"] == 0.0
    assert row["sim_s"] == pytest.approx(0.6)


def _ros_ready() -> bool:
    from rig_studies.campaign import ros_available

    return ros_available() is None


@pytest.mark.ros
@pytest.mark.skipif(not _ros_ready(), reason="ROS workspace (rclpy, roller_rig_msgs) not built")
def test_ros_path_matches_direct_and_writes_mcap(tmp_path):
    sc = scenario_from_dict(
        {
            **TINY,
            "seeds": [1],
            "currents_a": [1.5],
            "controllers": [],
            "duration_s": 0.3,
            "tail_s": 0.1,
        }
    )
    direct = run_campaign(sc, max_workers=1, progress=False)
    ros = run_campaign(sc, ros=True, max_workers=1, progress=False, mcap_dir=tmp_path)
    strip = [
        {k: v for k, v in r.items() if k not in ("path", "mcap_path")} for r in comparable(ros.rows)
    ]
    assert strip == [
        {k: v for k, v in r.items() if k not in ("path", "mcap_path")}
        for r in comparable(direct.rows)
    ]
    assert ros.rows[0]["path"] == "ros"
    mcap = tmp_path / "run0000.mcap"
    assert mcap.exists() and mcap.stat().st_size > 0


def _fig25_scenario(vehicle: str, **extra) -> Scenario:
    return scenario_from_dict(
        {
            "name": "fig25",
            "vehicle": vehicle,
            "speeds_kmh": [350],
            "currents_a": [0.0, 0.5, 1.0, 1.5],
            "excitation": "random_german_low",
            "seeds": [1],
            "duration_s": 3.0,
            "discard_s": 1.0,
            "tail_s": 1.0,
            **extra,
        }
    )


@pytest.mark.slow
def test_fig25_effect_on_the_demo_vehicle():
    """Seed 000 Fig. 25: above the passive-off critical speed RMS bogie acceleration falls
    as the MR current rises (13.25 g at 0 A to 10.1 g at 0.8 A, ratio 0.76). On
    sun2013_15dof (rig, 350 km/h, grounded damper) measured 26.0 → 17.9 m/s² from 0 to
    1.5 A (−31 %, 2026-12-17, the demo's settings); asserted < −15 % and monotone."""
    from rig_studies.report_tables import fig25_effect

    result = run_campaign(_fig25_scenario("sun2013_15dof"), progress=False)
    (effect,) = fig25_effect(result.rows)
    assert effect["change"] < -0.15, effect["rms_mps2"]
    assert effect["falls"]
    assert all(r["hunting"] for r in result.rows if r["current_a"] == 0.0)


@pytest.mark.slow
def test_fig25_effect_reversed_by_the_stiff_damper():
    """Control run of the mechanism behind the old reversed finding: the withdrawn damper
    (8 kN yield at 1 A) stiffens the secondary suspension and destabilises the carbody
    mode, so on high_speed_train at 350 km/h RMS *rises* with current (measured +47 %,
    0.428 → 0.629 g, 2026-12-12, with a 3 mm kick); asserted > +25 %."""
    from rig_studies.report_tables import fig25_effect

    stiff = {node: {"damper": "railway_secondary_lateral_stiff"} for node in NODES}
    sc = _fig25_scenario("high_speed_train", initial_wheelset_lateral_m=0.003, overrides=stiff)
    result = run_campaign(sc, progress=False)
    (effect,) = fig25_effect(result.rows)
    assert effect["change"] > 0.25, effect["rms_mps2"]
    assert not effect["falls"]
    by_current = {r["current_a"]: r for r in result.rows}
    assert by_current[1.5]["hunting"] and by_current[1.5]["limit_cycle_frequency_hz"] < 3.5
