"""The study report: every section and every plot, the Fig. 25 reading, the demo."""

from __future__ import annotations

import re

import pytest

from rig_studies.report import SECTIONS
from rig_studies.report_plots import PLOTS
from rig_studies.report_tables import fig25_effect

PNG = b"\x89PNG\r\n\x1a\n"


def _rows(values):
    rows = []
    for speed, currents in values.items():
        for current, rms in currents.items():
            rows.append(
                {
                    "speed_kmh": speed,
                    "strategy": "constant",
                    "current_a": current,
                    "rms_bogie_accel_mps2": rms,
                }
            )
    return rows


def test_fig25_effect_reading():
    rows = _rows({350.0: {0.0: 4.0, 0.5: 3.0, 1.5: 2.0}, 200.0: {0.0: 1.0, 0.5: 1.2, 1.5: 0.9}})
    rows.append(
        {
            "speed_kmh": 350.0,
            "strategy": "passive_off",
            "current_a": float("nan"),
            "rms_bogie_accel_mps2": 4.0,
        }
    )
    rows.append(
        {
            "speed_kmh": 350.0,
            "strategy": "hybrid",
            "current_a": float("nan"),
            "rms_bogie_accel_mps2": 0.1,
        }
    )
    e = {x["speed_kmh"]: x for x in fig25_effect(rows)}
    assert e[350.0]["falls"] and e[350.0]["change"] == pytest.approx(-0.5)
    assert e[350.0]["currents_a"] == [0.0, 0.5, 1.5]  # passive_off merged into 0 A
    assert not e[200.0]["falls"]


def _check_report(path):
    text = path.read_text()
    for section in SECTIONS:
        assert re.search(rf"^## {re.escape(section)}$", text, re.M), section
    for name in PLOTS.values():
        assert f"]({name})" in text, name
        data = (path.parent / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 5000, name
    assert (path.parent / "results.csv").exists()
    return text


def test_small_study_report_has_every_section_and_plot(tmp_path):
    from rig_cli.demo import run_study
    from rig_studies.scenario import scenario_from_dict

    sc = scenario_from_dict(
        {
            "name": "report-test",
            "speeds_kmh": [250, 350],
            "currents_a": [0.0, 1.5],
            "controllers": ["hybrid"],
            "excitation": "random_german_low",
            "duration_s": 0.6,
            "discard_s": 0.1,
            "tail_s": 0.3,
            "initial_wheelset_lateral_m": 0.003,
            "bifurcation": {"speeds_kmh": [350, 150], "duration_s": 0.6, "tail_s": 0.3},
            "linear": {"amplitudes_m": [0.005]},
        },
        source="inline",
    )
    study, report = run_study(sc, ros=False, workers=2, progress=False, out_root=tmp_path)
    assert report.parent.parent == tmp_path and report.name == "report.md"
    text = _check_report(report)
    assert "seed 000" in text and "275" in text and "319" in text and "328" in text
    assert "fixed disturbance" in text
    assert (report.parent / "bifurcation.csv").exists()


@pytest.mark.slow
def test_quick_demo_cli_end_to_end(tmp_path, capsys):
    from rig_cli.main import main

    assert main(["demo", "--quick", "--direct", "--no-progress", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    m = re.search(r"report: (\S+report\.md)", out)
    assert m, out
    from pathlib import Path

    _check_report(Path(m.group(1)))
    assert "passive-on (1 A)" in out and "seed 000" in out
