"""rigctl hil-check's verdicts (rig_ros/hil_check.py) on hand-made records: no ROS."""

from __future__ import annotations

import math

from rig_ros import hil_check as hc

RUN = 77
N = 4


def _reading(k: int, t: float, run_id: int = RUN, **kw) -> hc.Reading:
    values = {
        "bogie_accel": (0.1,) * 4,
        "carbody_accel": (0.01,) * 3,
        "stroke": (0.001,) * N,
        "stroke_rate": (0.01,) * N,
    }
    values.update(kw)
    return hc.Reading(t, run_id, k, **values)


def _answer(k: int, t: float, run_id: int = RUN, values=(1.0,) * N, **kw) -> hc.Answer:
    return hc.Answer(t, run_id, k, tuple(values), **kw)


def _lockstep(n: int, latency_s: float = 0.0005):
    """Readings 0..n-1 and their answers, one per millisecond."""
    readings = [_reading(k, k * 1e-3) for k in range(n)]
    answers = [_answer(k, k * 1e-3 + latency_s) for k in range(n)]
    return readings, answers


def _by_check(findings):
    return {f.check: f for f in findings}


def test_a_correct_loop_passes_every_handshake_check():
    readings, answers = _lockstep(100)
    findings, latency = hc.check_handshake(readings, answers, who="controller", lockstep=True)
    assert all(f.passed for f in findings), findings
    assert len(latency.samples_s) == 100
    assert "p50 0.500 ms" in latency.summary(1e-3)


def test_idempotent_repeats_pass_and_changed_repeats_fail():
    readings, answers = _lockstep(10)
    resent = [*readings, _reading(9, 0.2)]  # rig_sim re-sends the pending step
    repeat = [*answers, _answer(9, 0.2005)]
    findings, _ = hc.check_handshake(resent, repeat, who="controller", lockstep=True)
    assert _by_check(findings)["idempotence"].passed
    changed = [*answers, _answer(9, 0.2005, values=(0.5,) * N)]
    findings, _ = hc.check_handshake(resent, changed, who="controller", lockstep=True)
    bad = _by_check(findings)["idempotence"]
    assert bad.passed is False and "step 9 twice with different values" in bad.detail


def test_an_off_by_one_answer_in_lockstep_is_named():
    # step 0 answered right, then the controller names step k-1 for the reading of step k;
    # the loop stalls at step 1 (rig_sim re-sends it; the controller answers 0 again)
    readings = [_reading(0, 0.0), _reading(1, 0.001), _reading(1, 0.201), _reading(1, 0.401)]
    answers = [_answer(0, 0.0005), _answer(0, 0.0015), _answer(0, 0.2015), _answer(0, 0.4015)]
    findings, _ = hc.check_handshake(readings, answers, who="controller", lockstep=True,
                                     stalled=True)  # fmt: skip
    step = _by_check(findings)["step index"]
    assert step.passed is False
    assert step.detail.startswith("controller answered step 0 to sensors of step 1")


def test_an_off_by_one_answer_in_realtime_is_named():
    readings = [_reading(k, k * 2e-3) for k in range(50)]
    answers = [_answer(k - 1, k * 2e-3 + 3e-4) for k in range(1, 50)]
    findings, _ = hc.check_handshake(readings, answers, who="driver", lockstep=False)
    step = _by_check(findings)["step index"]
    assert step.passed is False and "to sensors of step" in step.detail


def test_run_id_zero_and_unknown_steps_are_violations():
    readings, answers = _lockstep(5)
    zero = [_answer(a.step, a.t_s, run_id=0) for a in answers]
    findings, _ = hc.check_handshake(readings, zero, who="driver", lockstep=True)
    assert "run_id 0" in _by_check(findings)["run_id"].detail
    before_window = [_answer(-3 + k, 0.0) for k in range(3)] + answers  # answers older readings
    findings, _ = hc.check_handshake(readings, before_window, who="driver", lockstep=True)
    assert _by_check(findings)["step index"].passed
    in_flight = [*answers, _answer(5, 0.0045)]  # its reading is still on its way
    findings, _ = hc.check_handshake(readings, in_flight, who="driver", lockstep=True)
    assert _by_check(findings)["step index"].passed
    far = [*answers, _answer(1000, 0.002)]
    findings, _ = hc.check_handshake(readings, far, who="driver", lockstep=True)
    step = _by_check(findings)["step index"]
    assert step.passed is False and "answered step 1000, which no reading named" in step.detail


def test_silence_is_a_violation_and_a_missed_answer_is_not_claimed_when_the_rig_moved_on():
    readings, _ = _lockstep(5)
    findings, _ = hc.check_handshake(readings, [], who="controller", lockstep=True)
    assert findings[0].passed is False and "controller silent" in findings[0].detail
    # the monitor lost answer 2, but the rig went on to step 3: it was answered
    readings, answers = _lockstep(5)
    findings, _ = hc.check_handshake(readings, answers[:2] + answers[3:], who="c", lockstep=True)
    assert _by_check(findings)["step index"].passed


def test_values_nan_out_of_range_wrong_length_and_bad_mode():
    limits = hc.Limits(n_dampers=N, max_current_a=1.5, max_damper_force_n=5e4,
                       command_modes=frozenset({"skyhook/on_off"}))  # fmt: skip
    ok = [_answer(0, 0.0, values=(0.0, 1.5, 0.2, 1.0), mode="skyhook/on_off")]
    assert hc.check_commands(ok, limits).passed
    for values, mode, words in (
        ((math.nan, 0, 0, 0), "skyhook/on_off", "not finite"),
        ((2.0, 0, 0, 0), "skyhook/on_off", "outside [0, 1.5] A"),
        ((1.0, 1.0), "skyhook/on_off", "has 2 values, expected 4"),
        ((1.0,) * N, "turbo", "not a documented mode"),
    ):
        finding = hc.check_commands([_answer(3, 0.0, values=values, mode=mode)], limits)
        assert finding.passed is False and words in finding.detail, finding
        assert "step 3" in finding.detail
    forces = [_answer(0, 0.0, values=(1e3,) * N, extra=(0.5,) * N)]
    assert hc.check_forces(forces, limits).passed
    big = [_answer(0, 0.0, values=(1e6,) * N, extra=(0.5,) * N)]
    assert "beyond" in hc.check_forces(big, limits).detail


def test_a_substitute_rig_is_judged_on_run_id_sequence_values_and_waiting():
    limits = hc.Limits()
    readings = [_reading(k, k * 1e-3) for k in range(5)]
    forces = [_answer(k, k * 1e-3 + 5e-4) for k in range(5)]
    assert all(f.passed for f in hc.check_readings(readings, limits, lockstep=True, forces=forces))
    zero = [_reading(k, k * 1e-3, run_id=0) for k in range(5)]
    assert not _by_check(hc.check_readings(zero, limits, lockstep=True))["run_id"].passed
    # one reading ahead of the force at the monitor is delivery order, not a violation ...
    late_one = [*forces[:2], _answer(2, 0.0035), *forces[3:]]
    found = _by_check(hc.check_readings(readings, limits, lockstep=True, forces=late_one))
    assert found["step sequence"].passed
    # ... a rig that publishes every step before the force of the one before does not wait
    late_all = [_answer(k, k * 1e-3 + 2e-3) for k in range(5)]
    found = _by_check(hc.check_readings(readings, limits, lockstep=True, forces=late_all))
    assert "published step 1 before the force answering step 0" in found["step sequence"].detail
    nan = [*readings, _reading(5, 0.005, stroke=(math.nan,) * N)]
    assert "not finite" in _by_check(hc.check_readings(nan, limits, lockstep=True))["values"].detail


def test_qos_names_the_incompatible_endpoint():
    good = hc.QosEndpoint("/rig/damper_force", "/rig/hil_driver", "publisher", "reliable",
                          "volatile", 10)  # fmt: skip
    assert hc.check_qos([good]).passed
    best_effort = hc.QosEndpoint("/rig/damper_force", "/rig/my_driver", "publisher",
                                 "best_effort", "volatile", 10)  # fmt: skip
    finding = hc.check_qos([good, best_effort])
    assert finding.passed is False and "/rig/my_driver" in finding.detail
    latched = hc.QosEndpoint("/rig/sensors", "/rig/my_ctrl", "subscription", "reliable",
                             "transient_local", 1)  # fmt: skip
    finding = hc.check_qos([latched])
    assert finding.passed is False and "transient_local" in finding.detail


def test_latency_is_judged_in_real_time_only():
    late = hc.Latency([3e-3] * 10)
    assert hc.check_latency(late, 1e-3, lockstep=True, max_late_fraction=0.5).passed
    finding = hc.check_latency(late, 1e-3, lockstep=False, max_late_fraction=0.5)
    assert finding.passed is False and "100.0 % later than one control period" in finding.detail


def test_watchdog_verdict_needs_the_flag_and_the_coils_at_zero():
    held = [_answer(k, 0.1 * k, extra=(1.2,) * N) for k in range(5)]
    assert not hc.check_watchdog(held, 1.5, who="d", stopped="c", within_s=1, stop_t_s=0).passed
    flag_only = [_answer(k, 0.1 * k, extra=(1.2,) * N, watchdog_active=True) for k in range(5)]
    assert (
        "stayed at"
        in hc.check_watchdog(flag_only, 1.5, who="d", stopped="c", within_s=1, stop_t_s=0).detail
    )
    tripped = [*held, _answer(6, 0.6, extra=(0.0,) * N, watchdog_active=True)]
    assert hc.check_watchdog(tripped, 1.5, who="d", stopped="c", within_s=1, stop_t_s=0).passed


def test_report_and_verdict():
    findings = [hc.Finding("a", True, "fine"), hc.Finding("b", None, "skipped")]
    assert hc.verdict(findings) == 0
    findings.append(hc.Finding("c", False, "broken | badly"))
    assert hc.verdict(findings) == 1
    text = hc.markdown_report("t", [("mode", "lockstep")], findings)
    assert "| c | FAIL | broken / badly |" in text and "**FAIL**: 1 violation(s)" in text
