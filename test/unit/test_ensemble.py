"""Ensembles: the fused compiled loop reproduces DirectLoop bit for bit; results do not
depend on the number of worker processes."""

from __future__ import annotations

import numpy as np
import pytest

from rig_loop.composition import loop_parameters
from rig_loop.direct import DirectLoop
from rig_loop.ensemble import SIGNALS, fused_run, monte_carlo_sets, run_ensemble

PERTURB = {"initial_wheelset_lateral_m": 2e-3}
SINE = "{type: sinusoidal, lateral_amplitude_m: 0.003, wavelength_m: 20}"


@pytest.mark.parametrize(
    "overrides",
    [
        {"rig_sim": {"speed_kmh": 300.0, "initial_wheelset_lateral_m": 0.003}},
        {"rig_sim": {"excitation": SINE}, "damper_ctrl": {"variant": "continuous"}},
        {"rig_sim": PERTURB, "damper_ctrl": {"strategy": "passive_on"}},
        {"rig_sim": PERTURB, "damper_ctrl": {"strategy": "skyhook"}},
    ],
)  # fmt: skip
def test_fused_run_is_bit_identical_to_direct_loop(overrides):
    n = 600
    a = DirectLoop(loop_parameters(overrides=overrides))
    rec = a.run(n).arrays()
    b = DirectLoop(loop_parameters(overrides=overrides))
    res = fused_run(b, n)
    for key in SIGNALS:
        assert np.array_equal(rec[key], res.signals[key]), key
    assert np.array_equal(a.rig.simulator.state_vector, b.rig.simulator.state_vector)
    assert b.rig.simulator.step_index == n
    assert np.array_equal(a.rig.reading.carbody_lateral_accel, b.rig.reading.carbody_lateral_accel)
    assert np.array_equal(a.driver.dampers.z, b.driver.dampers.z)
    assert np.abs(rec["damper_force"]).max() > 10.0  # the dampers did work


def test_record_every_decimates():
    ov = {"rig_sim": {"initial_wheelset_lateral_m": 0.002}}
    full = fused_run(DirectLoop(loop_parameters(overrides=ov)), 100)
    dec = fused_run(DirectLoop(loop_parameters(overrides=ov)), 100, record_every=10)
    assert dec.signals["positions"].shape[0] == 10
    assert np.array_equal(full.signals["positions"][::10], dec.signals["positions"])
    assert np.array_equal(full.final_state, dec.final_state)


def test_ensemble_independent_of_worker_count():
    sets = monte_carlo_sets(3, seed=4)
    assert sets == monte_carlo_sets(3, seed=4)
    one = run_ensemble(sets, 200, workers=1, record_every=5)
    two = run_ensemble(sets, 200, workers=2, record_every=5)
    assert len(one) == len(two) == 3
    for r1, r2 in zip(one, two, strict=True):
        assert r1.parameters == r2.parameters
        assert np.array_equal(r1.final_state, r2.final_state)
        for key in SIGNALS:
            assert np.array_equal(r1.signals[key], r2.signals[key])
    assert not np.array_equal(one[0].final_state, one[1].final_state)  # sets differ


def test_fused_run_rejects_what_it_does_not_cover():
    loop = DirectLoop(loop_parameters())
    loop.run(1)
    with pytest.raises(ValueError, match="freshly built"):
        fused_run(loop, 10)


def test_bench_readme_section_is_the_only_change(tmp_path):
    from rig_cli.bench import BEGIN, END, readme_table, write_readme

    readme = tmp_path / "README.md"
    readme.write_text(f"# title\ntext\n{BEGIN}\nold table\n{END}\nafter\n")
    write_readme(readme_table([("figure a", "1.0x", "base")], 1.5), readme)
    text = readme.read_text()
    assert text.startswith(f"# title\ntext\n{BEGIN}\n| figure | value |")
    assert text.endswith(f"{END}\nafter\n")
    assert "old table" not in text and "| figure a | 1.0x | base |" in text
    readme.write_text("no markers\n")
    with pytest.raises(ValueError, match="bench:begin"):
        write_readme("x", readme)


def test_a_batch_of_different_runs_reproduces_each_direct_loop():
    """Runs batched together (different speeds, laws, variants, dampers' currents) give
    each run's DirectLoop numbers bit for bit, and runs that cannot share a batch (with and
    without excitation) are split into separate batches."""
    from rig_loop.ensemble import fused_runs

    sets = [
        {"rig_sim": {"speed_kmh": 160.0, **PERTURB}, "damper_ctrl": {"strategy": "passive_off"}},
        {"rig_sim": {"speed_kmh": 240.0, **PERTURB}, "damper_ctrl": {"variant": "continuous"}},
        {"rig_sim": {"speed_kmh": 300.0, **PERTURB}, "damper_ctrl": {"strategy": "skyhook"}},
        {"rig_sim": {"excitation": SINE}, "damper_ctrl": {"alpha": 0.7}},
        {"rig_sim": {"speed_kmh": 200.0, "excitation": SINE}},
    ]
    n = 400
    batched = fused_runs([DirectLoop(loop_parameters(overrides=s)) for s in sets], n, 3,
                         chunk_steps=150)  # fmt: skip
    for s, res in zip(sets, batched, strict=True):
        alone = DirectLoop(loop_parameters(overrides=s))
        rec = alone.run(n).arrays()
        for key in SIGNALS:
            assert np.array_equal(rec[key][::3], res.signals[key]), (s, key)
        assert np.array_equal(alone.rig.simulator.state_vector, res.final_state)
    assert not np.array_equal(batched[0].final_state, batched[1].final_state)


def test_without_the_c_kernels_runs_go_one_at_a_time_with_the_same_numbers(monkeypatch):
    """No C compiler (rig_sim.core.native.AVAILABLE False): fused_runs falls back to single runs
    on the numba kernels, with the batch's numbers."""
    from rig_loop.ensemble import fused_runs
    from rig_sim.core import native

    sets = [{"rig_sim": {"speed_kmh": v, **PERTURB}} for v in (180.0, 250.0)]

    def run() -> list:
        return fused_runs([DirectLoop(loop_parameters(overrides=s)) for s in sets], 200)

    batched = run()
    monkeypatch.setattr(native, "AVAILABLE", False)
    for a, b in zip(batched, run(), strict=True):
        for key in SIGNALS:
            assert np.array_equal(a.signals[key], b.signals[key]), key
