"""rig_sim's realtime pacing (RealtimeSchedule): how deadlines, catch-up, skips and misses are
counted, with made-up times; one test checks against the real clock that sleeping to a slot
never wakes early (an ordering, not a timing limit)."""

from __future__ import annotations

import pytest

from rig_sim.core.rig_station import RealtimeSchedule

T = 0.001


def test_on_time_steps_are_due_one_period_apart_and_never_missed():
    schedule = RealtimeSchedule(T, start_s=10.0)
    for k in range(1, 6):
        due = schedule.next_start_s()
        assert due == pytest.approx(10.0 + k * T)
        schedule.record(due + 0.1 * T, due + 0.5 * T)
    assert (schedule.steps, schedule.misses, schedule.skipped) == (5, 0, 0)


def test_a_step_finishing_after_its_deadline_is_a_miss_and_the_next_ones_catch_up():
    schedule = RealtimeSchedule(T, start_s=0.0, max_catch_up=10)
    schedule.record(1.0 * T, 4.5 * T)  # slot 1, due by 2 T, done at 4.5 T: a miss
    assert schedule.misses == 1
    # slots 2 and 3 are overdue: run back to back, each done after its deadline
    assert schedule.next_start_s() == pytest.approx(2 * T)
    schedule.record(4.5 * T, 4.7 * T)  # slot 2: deadline 3 T
    schedule.record(4.7 * T, 4.9 * T)  # slot 3: deadline 4 T
    schedule.record(4.9 * T, 4.95 * T)  # slot 4: deadline 5 T, made it
    assert (schedule.misses, schedule.skipped) == (3, 0)
    assert schedule.next_start_s() == pytest.approx(5 * T)  # back on the wall-clock grid


def test_a_backlog_beyond_max_catch_up_is_skipped_and_each_skipped_period_counts():
    schedule = RealtimeSchedule(T, start_s=0.0, max_catch_up=3)
    schedule.record(1.0 * T, 20.2 * T)  # slot 1 overran by ~18 periods
    # slots 2..19 had their due time pass: 18 overdue > 3, so they are skipped
    assert schedule.skipped == 18
    assert schedule.misses == 1 + 18
    assert schedule.next_start_s() == pytest.approx(20 * T)
    assert "skipped periods 18" in schedule.summary(1 / T)


def test_sleep_until_due_never_returns_before_the_slot_is_due():
    import time

    schedule = RealtimeSchedule(0.02, time.monotonic())
    for _ in range(3):
        schedule.sleep_until_due()
        woke = time.monotonic()
        assert woke >= schedule.next_start_s()
        schedule.record(woke, woke)


def test_percentiles_cover_the_last_window_steps_and_maxima_the_whole_run():
    """Issue 15: the timing record is bounded (fixed ring buffers) whatever the run's length,
    so percentiles cover the newest ``window`` steps, while maxima and counts stay exact."""
    schedule = RealtimeSchedule(T, start_s=0.0, window=100)
    due = schedule.next_start_s()
    schedule.record(due + 0.5 * T, due + 0.9 * T)  # one late, slow step at the start
    for _ in range(300):
        due = schedule.next_start_s()
        schedule.record(due, due + 0.2 * T)
    line = schedule.summary(1 / T)
    assert schedule.steps == 301
    # the slow first step is out of the window: percentiles see only the 0.2 ms steps
    assert "step+publish p50 0.200 ms p99 0.200 ms max 0.400 ms" in line
    assert "lateness p99 0.000 ms max 0.500 ms" in line
    assert "(percentiles: last 100 steps)" in line
    assert all(
        len(ring) == 100
        for ring in (schedule._lateness, schedule._durations, schedule._period_errors)
    )


def test_a_fifo_rig_sim_without_cpu_affinity_confines_itself_to_one_cpu_and_leaves_the_rest():
    """issue 18 item 3: the default asks for SCHED_FIFO 50, but never on every CPU (on 2
    cores an unpinned FIFO rig_sim starved the driver's watchdog, 20 ms -> 300 ms)."""
    from rig_sim.core.rig_station import PARAMETERS, stepping_placement

    default = next(spec.default for spec in PARAMETERS if spec.name == "realtime_priority")
    assert default == 50
    placed = stepping_placement(50, "", [0, 1], nodes_in_process=1)
    assert (placed.fifo, placed.confine_to) == (True, "1")
    assert stepping_placement(50, "", [2, 5, 3], 1).confine_to == "5"
    assert stepping_placement(50, "0", [0, 1], 1) == type(placed)(True, "", "")  # user's pin
    for refused in (
        stepping_placement(0, "", [0, 1], 1),  # switched off
        stepping_placement(50, "", [0], 1),  # one CPU: nothing left for the peers
        stepping_placement(50, "", [0, 1], 3),  # rig_bringup's one process
    ):
        assert not refused.fifo and not refused.confine_to and refused.note.startswith("normal")
    assert stepping_placement(50, "0", [0, 1], 3).fifo  # pinned on purpose: as asked
