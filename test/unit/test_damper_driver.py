"""Current driver: first-order step response, saturation, slew limit, watchdog, rejects."""

from __future__ import annotations

import math

import numpy as np
import pytest

from damper_ctrl.core.driver import CurrentDriver
from damper_ctrl.core.mr_damper import load_damper

T = 1e-3


def make(**kw) -> CurrentDriver:
    args = dict(
        time_constant_s=0.010,
        max_current_a=1.5,
        slew_rate_a_per_s=math.inf,
        watchdog_timeout_s=0.020,
        period_s=T,
    )
    args.update(kw)
    return CurrentDriver(4, **args)


def test_step_response_matches_time_constant():
    tau = 0.010
    d = make(time_constant_s=tau, watchdog_timeout_s=10.0)
    d.command([1.0] * 4, 0.0)
    out = np.array([d.step(k * T)[0] for k in range(1, 101)])
    t = np.arange(1, 101) * T
    assert np.allclose(out, 1.0 - np.exp(-t / tau), rtol=0, atol=1e-12)
    # 63.2 % at one time constant (closed form of a first-order lag)
    assert out[9] == pytest.approx(1 - math.exp(-1), abs=1e-12)


def test_saturation_clamps_and_counts():
    d = make(watchdog_timeout_s=10.0)
    assert d.command([5.0, -1.0, 0.7, 1.5], 0.0)
    assert d.clamped_count == 1 and d.clamped_value_count == 2
    for k in range(1, 300):
        cur = d.step(k * T)
    assert np.allclose(cur, [1.5, 0.0, 0.7, 1.5], atol=1e-9)
    assert np.all((cur >= 0) & (cur <= 1.5))


def test_slew_limit_holds():
    slew = 100.0  # A/s -> 0.1 A per 1 ms period
    d = make(time_constant_s=0.0, slew_rate_a_per_s=slew, watchdog_timeout_s=10.0)
    d.command([1.5, 0.3, 1.0, 0.0], 0.0)
    prev = np.zeros(4)
    history = []
    for k in range(1, 40):
        cur = d.step(k * T)
        assert np.all(np.abs(cur - prev) <= slew * T + 1e-12)
        history.append(cur)
        prev = cur
    assert np.allclose(history[0], [0.1, 0.1, 0.1, 0.0])
    assert np.allclose(history[14], [1.5, 0.3, 1.0, 0.0])  # 15 periods to reach 1.5 A
    # and down again
    d.command([0.0] * 4, 0.04)
    cur = d.step(0.041)
    assert np.allclose(prev - cur, [0.1, 0.1, 0.1, 0.0])


def test_watchdog_drives_to_zero_within_configured_time():
    tau, timeout = 0.010, 0.020
    d = make(time_constant_s=tau, watchdog_timeout_s=timeout, slew_rate_a_per_s=150.0)
    t = 0.0
    for k in range(100):  # commands flowing: settles at 1.2 A
        t = k * T
        d.command([1.2] * 4, t)
        d.step(t)
    last = t
    trip_time = None
    k = 100
    while trip_time is None:
        t = k * T
        d.step(t)
        if d.watchdog_tripped:
            trip_time = t
        k += 1
    # the target is cut at the first period past the timeout
    assert trip_time - last == pytest.approx(timeout + T, abs=1e-9)
    assert np.all(d.target_a == 0.0) and d.watchdog_trips == 1
    # the coil then falls with its time constant: < 1 % of 1.2 A after ~5 tau
    n_decay = int(math.ceil(tau * math.log(100) / T)) + 1
    for j in range(n_decay):
        cur = d.step(trip_time + (j + 1) * T)
    assert np.all(cur < 0.012)
    # a new command clears the trip
    assert d.command([0.5] * 4, t + 1.0)
    d.step(t + 1.0 + T)
    assert not d.watchdog_tripped and np.all(d.target_a == 0.5)


def test_no_command_ever_stays_at_zero_and_trips():
    d = make()
    for k in range(30):
        cur = d.step(k * T)
    assert np.all(cur == 0.0) and d.watchdog_tripped


@pytest.mark.parametrize(
    "bad",
    [[1.0, 1.0, 1.0], [1.0] * 5, [1.0, math.nan, 1.0, 1.0], [math.inf] * 4, ["a"] * 4, None],
)
def test_rejects_bad_commands_and_counts(bad):
    d = make(watchdog_timeout_s=10.0)
    d.command([0.4] * 4, 0.0)
    assert d.command(bad, 0.001) is False
    assert d.rejected_count == 1
    for k in range(1, 200):
        cur = d.step(k * T)
    assert np.allclose(cur, 0.4)  # the last good command still stands


def test_invalid_settings_raise_naming_key():
    with pytest.raises(ValueError, match="time_constant_s"):
        make(time_constant_s=-1.0)
    with pytest.raises(ValueError, match="max_current_a"):
        make(max_current_a=0.0)
    with pytest.raises(ValueError, match="watchdog_timeout_s"):
        make(watchdog_timeout_s=math.nan)
    with pytest.raises(ValueError, match="n_dampers"):
        CurrentDriver(
            0, time_constant_s=0.01, max_current_a=1, slew_rate_a_per_s=1, watchdog_timeout_s=1
        )


def test_driver_from_damper_file():
    p = load_damper("railway_secondary_lateral")
    d = CurrentDriver.from_damper(p, 4)
    assert d.max_current_a == 1.5 and d.time_constant_s == p.driver.time_constant_s


@pytest.mark.parametrize("mode", ["peer/const", "", "hybrid/", "hybrid/on-off", "HYBRID/on_off"])
def test_station_rejects_a_command_mode_outside_the_documented_set(mode):
    """DamperCurrent.mode is one of DamperCurrent.msg's strategies, alone or /variant: any
    other string is rejected whole and counted like the other malformed commands."""
    from damper_ctrl.core.driver_station import build_driver_station

    station = build_driver_station({"mode": "lockstep"})
    assert station.on_sensors(0, 0.0, [0.0] * 4, [0.0] * 4) is None  # waits for the command
    assert station.on_command(0, [1.0] * 4, mode) is None
    counters = station.command_counters
    assert counters.accepted == 0 and counters.rejected["mode"] == 1
    assert repr(mode) in counters.last_rejection
    assert counters.as_dict()["rejected_total"] == 1
    # the valid command for the same step is then taken and answered
    answer = station.on_command(0, [1.0] * 4, "hybrid/on_off")
    assert answer is not None and answer.answers_step_index == 0


@pytest.mark.parametrize(
    "mode", ["hybrid/on_off", "skyhook/continuous", "passive_off/on_off", "constant", "passive_on"]
)
def test_station_accepts_the_documented_command_modes(mode):
    from damper_ctrl.core.driver_station import build_driver_station

    station = build_driver_station({"mode": "lockstep"})
    station.on_sensors(0, 0.0, [0.0] * 4, [0.0] * 4)
    assert station.on_command(0, [0.5] * 4, mode) is not None
    assert station.command_counters.rejected["mode"] == 0


def test_a_bad_mode_is_counted_as_such_even_for_a_stale_step():
    """Content before sequence: a test injecting a bad mode from a watcher that trails the
    loop once saw it counted stale, and its mode counter never moved."""
    from damper_ctrl.core.driver_station import build_driver_station

    station = build_driver_station({"mode": "lockstep"})
    station.on_sensors(5, 0.005, [0.0] * 4, [0.0] * 4)
    station.on_command(5, [1.0] * 4, "constant")
    assert station.on_command(1, [1.0] * 4, "peer/const") is None
    assert station.command_counters.rejected["mode"] == 1
    assert station.command_counters.rejected["stale"] == 0
