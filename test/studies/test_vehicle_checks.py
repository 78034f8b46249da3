"""The seed vehicles checked against their sources (docs/vehicles.md)."""

from __future__ import annotations

import math

import pytest

from rig_studies import seed001_check as s1
from rig_studies import vehicle_checks as vc

# --------------------------------------------------------------------------- LRV (seed 003)


def test_lrv_as_configured_hunts_below_service_speed_by_a_wheelset_mode():
    r = vc.lrv_critical_speed()
    assert r.critical_speed_kmh == pytest.approx(50.6, abs=1.0)
    assert "wheelset lateral" in r.limiting_mode
    assert r.critical_speed_kmh < 70.0  # the seed 003 service speed (Table 3.1)


def test_lrv_primary_dampers_are_the_mechanism():
    """Without T3.6's primary dampers the wheelset modes reach the closed-form bound of
    one wheelset on a fixed frame with the same primary springs (REFERENCE §2)."""
    no_dampers = vc.lrv_critical_speed(
        {"primary.longitudinal_damping_ns_per_m": 0.0, "primary.lateral_damping_ns_per_m": 0.0}
    )
    closed = vc.wheelset_on_frame_kmh()
    assert no_dampers.critical_speed_kmh > 70.0
    assert "wheelset lateral" in no_dampers.limiting_mode
    assert no_dampers.critical_speed_kmh == pytest.approx(closed, rel=0.05)
    # the candidates that are not the mechanism move Vc by less than 15 %
    base = vc.lrv_critical_speed().critical_speed_kmh
    for ov in (
        {"contact.longitudinal_creep_n": 4.10e6, "contact.lateral_creep_n": 3.685e6},
        {"contact.gravitational_stiffness_factor": 0.0},
        {"wheelset.rolling_radius_m": 0.42},
    ):
        assert vc.lrv_critical_speed(ov).critical_speed_kmh == pytest.approx(base, rel=0.15)


def test_lrv_t36_damping_overdamps_the_suspension():
    ratios = vc.lrv_damping_ratios()
    assert all(z > 1.0 for z in ratios.values()), ratios


def test_wheelset_on_frame_closed_form_matches_the_fixed_frame_vehicle():
    """The closed form used above agrees with the eigenvalue search on the project's own
    single-wheelset vehicle (so the LRV comparison compares like with like)."""
    from rig_sim.core.stability import critical_speeds
    from rig_sim.core.vehicle import build_model, load_vehicle

    v = load_vehicle("single_wheelset_fixed_frame")
    r = critical_speeds(build_model(v, mr_dampers=False), 2.0, 150.0, n_grid=120)
    assert vc.wheelset_on_frame_kmh("single_wheelset_fixed_frame") == pytest.approx(
        r.overall_mps * 3.6, rel=0.01
    )


# ------------------------------------------------------------------- commuter (seed 001)


def test_seed001_trusted_values_are_internally_consistent():
    """At 1 rad/s |acceleration| = |displacement| numerically: every trusted pair agrees
    within 5 %, and each of the five restored cells was ten times off as printed."""
    cases = s1.seed_cases()
    assert len(cases) == 22
    slips = 0
    for c in cases:
        d, a = c.seed["displacement"], c.seed["acceleration"]
        assert a.value / d.value == pytest.approx(1.0, abs=0.05), (c.table, c.label)
        for cell in (d, a):
            if cell.note.startswith("slip"):
                slips += 1
                other = a if cell is d else d
                assert other.value / cell.printed == pytest.approx(10.0, rel=0.06)
    assert slips == 5


def test_seed001_benchmark_column_is_one_run():
    bench = [c for c in s1.seed_cases() if not c.overrides]
    bench += [
        c
        for c in s1.seed_cases()
        if c.label in ("k1y=3.9e+05", "c1y=1.8e+03", "k2y=4.5e+03", "c2y=4.5e+03")
    ]
    assert len(bench) == 5
    for q in s1.QUANTITIES:
        vals = {c.seed[q].value for c in bench}
        finite = {v for v in vals if math.isfinite(v)}
        assert len(finite) == 1, (q, vals)
    t7 = next(c for c in s1.seed_cases() if c.table == "T7" and c.label == "benchmark")
    assert not math.isfinite(t7.seed["yaw"].value)  # 0.002076 contradicts 0.001436


def test_seed001_verdicts():
    sv = s1.SeedValue(0.028)
    assert s1._verdict(0.030, sv, 0.2) == ("PASS", pytest.approx(0.030 / 0.028))
    assert s1._verdict(0.040, sv, 0.2)[0] == "FAIL"
    assert s1._verdict(0.040, s1.SeedValue(0.002, math.nan), 0.2)[0] == "UNTRUSTED"


@pytest.mark.slow
def test_seed001_side_by_side_and_roll_control():
    """Benchmark case: our carbody rolls ~10x more than seed 001 says (FAIL); with roll
    restrained the roll RMS comes within tolerance (the FAIL-EXPLAINED mechanism)."""
    bench = [c for c in s1.seed_cases() if c.table == "T7" and c.label == "benchmark"]
    cmp = s1.compare(cases=bench)
    rows = {r.quantity: r for r in cmp.rows}
    assert rows["roll"].verdict == "FAIL" and rows["roll"].ratio > 5.0
    s1.apply_controls(cmp)
    rows = {r.quantity: r for r in cmp.rows}
    assert rows["roll"].verdict == "FAIL-EXPLAINED"
    assert rows["roll"].explained_by == "roll-restrained"
    text = s1.format_table(cmp)
    assert "summary:" in text and "roll-restrained" in text


def test_seed001_own_equations_cannot_give_its_roll_table():
    """Seed 001 Eq. 6 and 8 with Table 2 as printed roll the car body ~10x more than its
    Table 3 benchmark (0.001291 rad): the printed set and the printed RMS do not belong
    together, whatever our model does."""
    r = s1.seed_equations_carbody_rms()
    assert r["roll"] > 5 * 0.001291
    assert r["displacement"] < 0.028


def test_lrv_hunts_at_seed003_speed_in_the_time_domain_unless_primary_dampers_go():
    """At 60 km/h (seed 003's run speed) the configured LRV settles into a hunting cycle
    of millimetres after a 2 mm kick; without the primary dampers the kick dies out."""
    assert vc.lrv_hunting_amplitude_mm({}, duration_s=8.0) > 2.0
    assert vc.lrv_hunting_amplitude_mm(vc.HUNTING_RUNS["no primary dampers"], duration_s=8.0) < 0.5


def test_vehicle_check_is_a_rigctl_subcommand(capsys):
    from rig_cli.main import build_parser, main

    parser, _ = build_parser()
    args = parser.parse_args(["vehicle-check", "seed001", "--quick", "--markdown"])
    assert args.which == "seed001" and args.quick and args.markdown
    with pytest.raises(SystemExit):
        parser.parse_args(["vehicle-check", "nonsense"])
    with pytest.raises(SystemExit):
        main(["vehicle-check", "--help"])
    assert "seed001" in capsys.readouterr().out
