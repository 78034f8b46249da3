"""Monte Carlo reliability: intervals, a case with a known answer, reproducibility."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest
from scipy import stats

from rig_studies import reliability as rl

A, B = 1.0, 3.0  # y = A + B·x
X0 = 10.0  # nominal x; std 15 % -> 1.5


def linear_response(params, context):
    return {"y": A + B * params["x"]}


def _threshold(p: float) -> float:
    return A + B * (X0 + 0.15 * X0 * stats.norm.ppf(1 - p))


def test_wilson_and_clopper_pearson_known_values():
    assert rl.wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert rl.wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert rl.clopper_pearson_interval(0, 10) == pytest.approx((0.0, 0.3085), abs=1e-4)
    assert rl.clopper_pearson_interval(5, 10) == pytest.approx((0.1871, 0.8129), abs=1e-4)
    with pytest.raises(ValueError):
        rl.wilson_interval(3, 2)


def test_wilson_coverage_close_to_nominal():
    rng = np.random.default_rng(0)
    p, n = 0.05, 200
    k = rng.binomial(n, p, size=2000)
    covered = [lo <= p <= hi for lo, hi in (rl.wilson_interval(int(i), n) for i in k)]
    assert 0.92 <= np.mean(covered) <= 0.98


@pytest.mark.parametrize("p_true", [0.1, 0.02])
def test_exceedance_of_linear_response_to_normal_input_inside_ci(p_true):
    res = rl.monte_carlo(linear_response, {"x": X0}, 4000, seed=7, max_workers=1)
    e = rl.exceedance(res.metric("y"), _threshold(p_true))
    assert e.n == 4000
    assert e.ci_low <= p_true <= e.ci_high
    assert e.ci_high - e.ci_low < 4 * math.sqrt(p_true * (1 - p_true) / 4000) * 1.96
    # the mean and std of a linear response are known too
    y = res.metric("y")
    assert y.mean() == pytest.approx(A + B * X0, abs=4 * B * 1.5 / math.sqrt(4000))
    assert y.std() == pytest.approx(B * 1.5, rel=0.05)


def test_reproducible_for_a_seed_and_independent_of_executor():
    a = rl.monte_carlo(linear_response, {"x": X0, "z": 2.0}, 50, seed=3, max_workers=1)
    b = rl.monte_carlo(linear_response, {"x": X0, "z": 2.0}, 50, seed=3, max_workers=2)
    c = rl.monte_carlo(linear_response, {"x": X0, "z": 2.0}, 50, seed=4, max_workers=1)
    np.testing.assert_array_equal(a.samples, b.samples)
    assert a.outputs == b.outputs
    assert not np.array_equal(a.samples, c.samples)


def test_truncation_at_physical_bounds():
    s = rl.sample_parameters({"k": 1.0}, 5000, rel_std=1.0, seed=0)
    assert s.min() >= 0.0
    s2 = rl.sample_parameters({"k": 1.0}, 5000, rel_std=0.15, bounds={"k": (0.9, 1.1)}, seed=0)
    assert s2.min() >= 0.9 and s2.max() <= 1.1
    s3 = rl.sample_parameters({"k": 1.0}, 20000, rel_std=0.15, seed=1)
    assert s3.std() == pytest.approx(0.15, rel=0.03)
    with pytest.raises(ValueError):
        rl.sample_parameters({"k": 0.0}, 10)


def test_convergence_curve_ends_at_the_full_estimate():
    v = np.r_[np.zeros(90), np.ones(10)]
    c = rl.convergence(np.random.default_rng(0).permutation(v), 0.5)
    assert c["n"][-1] == 100 and c["p"][-1] == pytest.approx(0.1)
    assert np.all(c["ci_low"] <= c["p"]) and np.all(c["p"] <= c["ci_high"])


def test_time_domain_run_indices():
    sc = rl.Scenario(duration_s=1.5, discard_s=0.2, speed_kmh=300.0)
    out = rl.run_time_domain({"secondary.lateral_damping_ns_per_m": 2.0e4}, sc)
    for key in (
        "y_over_q",
        "sperling_lateral",
        "peak_carbody_accel_mps2",
        "peak_bogie_accel_mps2",
        "en14363_rms_mps2",
        "hunting_alarm",
        "critical_speed_kmh",
    ):
        assert key in out
    assert 0 < out["y_over_q"] < 5 and out["peak_bogie_accel_mps2"] > 0
    assert out["hunting_alarm"] in (0.0, 1.0)


def test_a_vehicle_sampled_in_memory_runs_as_its_file_would(tmp_path):
    """The Monte Carlo runs take their sampled vehicle in memory (Vehicle.with_overrides),
    no longer through a temporary vehicle file: the same run, bit for bit."""
    import yaml

    from rig_common.resources import resolve_config
    from rig_loop.composition import loop_parameters
    from rig_loop.direct import DirectLoop
    from rig_sim.core.vehicle import load_vehicle

    overrides = {"contact.conicity": 0.4, "secondary.lateral_damping_ns_per_m": 2.1e4}
    data = yaml.safe_load(resolve_config("vehicles", "high_speed_train").read_text())
    for key, value in overrides.items():
        section, leaf = key.split(".", 1)
        data[section][leaf] = value
    (tmp_path / "v.yaml").write_text(yaml.safe_dump(data))

    def run(vehicle_parameter, vehicle=None):
        values = loop_parameters(overrides={"rig_sim": {"vehicle": vehicle_parameter}})
        return DirectLoop(values, vehicle=vehicle).run(300).arrays()["positions"]

    from_file = run(str(tmp_path / "v.yaml"))
    in_memory = run("high_speed_train", load_vehicle("high_speed_train", overrides))
    assert np.array_equal(from_file, in_memory)
    with pytest.raises(ValueError, match="contact.conicity = -1.0"):
        load_vehicle("high_speed_train", {"contact.conicity": -1.0})


def _cli(argv):
    from rig_cli import studies as cli_studies

    parser = argparse.ArgumentParser(prog="rigctl")
    sub = parser.add_subparsers(dest="command")
    cli_studies.register(sub)
    args = parser.parse_args(argv)
    return args.func(args)


def test_cli_uncertainty_linear_writes_report(tmp_path, capsys):
    code = _cli(
        [
            "uncertainty",
            "--response",
            "linear",
            "-n",
            "16",
            "--workers",
            "1",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    md = (tmp_path / "report.md").read_text()
    assert "Wilson" in md and "linearly_unstable" in md
    assert (tmp_path / "distributions.png").stat().st_size > 1000
    assert (tmp_path / "convergence.png").is_file()
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["n"] == 16 and len(data["samples"]) == 16


def test_cli_sensitivity_writes_report(tmp_path, capsys):
    code = _cli(
        [
            "sensitivity",
            "--vehicle",
            "single_wheelset_fixed_frame",
            "--points",
            "5",
            "--workers",
            "1",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    md = (tmp_path / "report.md").read_text()
    assert "Dominant parameters" in md and "seed 000" in md
    for png in (
        "critical_speed_vs_parameter.png",
        "sensitivity_vs_parameter.png",
        "average_sensitivity.png",
    ):
        assert (tmp_path / png).stat().st_size > 1000


def test_cli_bad_override_is_an_error(tmp_path, capsys):
    assert _cli(["uncertainty", "--set", "nope", "--out", str(tmp_path)]) == 2
    assert "KEY=VALUE" in capsys.readouterr().err


@pytest.mark.slow
def test_time_domain_monte_carlo_small():
    res = rl.run_reliability(rl.Scenario(duration_s=1.5, discard_s=0.2), 8, seed=1)
    assert res.n == 8 and len(res.exceedances()) == 4


def test_the_batched_monte_carlo_equals_one_run_at_a_time():
    """Issue 18, item 1: the time-domain Monte Carlo on the batched kernel gives exactly
    what one run at a time gives, for the same samples (incl. a hunting-prone draw)."""
    sc = rl.Scenario(duration_s=0.4, discard_s=0.1, speed_kmh=300.0, linear_critical_speed=False)
    nominal = {k: v for k, v in rl.default_parameters().items() if "lateral" in k}
    one = rl.monte_carlo(rl._time_domain_response, nominal, 5, context=sc, seed=2, max_workers=1)
    batched = rl.monte_carlo(
        rl._time_domain_response, nominal, 5, context=sc, seed=2, max_workers=1,
        fn_many=rl._time_domain_response_many,
    )  # fmt: skip
    assert batched.outputs == one.outputs
    assert len({o["peak_bogie_accel_mps2"] for o in one.outputs}) == 5  # five distinct runs
