"""rigctl stability subcommands, driven through an argparse parser built in the test."""

from __future__ import annotations

import argparse
import json

import pytest

from rig_cli import stability as cli_stability


def _run(argv: list[str], capsys) -> tuple[int, str, str]:
    parser = argparse.ArgumentParser(prog="rigctl")
    sub = parser.add_subparsers(dest="command")
    cli_stability.register(sub)
    args = parser.parse_args(argv)
    code = args.func(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_critical_speed_json_single_wheelset(capsys):
    code, out, _ = _run(
        ["critical-speed", "--vehicle", "single_wheelset_fixed_frame", "--json"], capsys
    )
    assert code == 0
    data = json.loads(out)
    assert data["overall_kmh"] == pytest.approx(56.0148 * 3.6, rel=1e-3)  # Routh-Hurwitz value
    assert data["limiting_mode"]


def test_critical_speed_with_override_and_sensitivity(capsys):
    code, out, _ = _run(
        [
            "critical-speed",
            "--vehicle",
            "high_speed_train",
            "--set",
            "contact.conicity=0.52",
            "--sensitivity",
            "secondary.lateral_damping_ns_per_m",
        ],
        capsys,
    )
    assert code == 0
    assert "limited by" in out and "sensitivity S[secondary.lateral_damping_ns_per_m]" in out


def test_bad_override_is_a_clean_error(capsys):
    code, _, err = _run(["critical-speed", "--set", "contact.conicity=-1"], capsys)
    assert code == 2 and "contact.conicity" in err
    code, _, err = _run(["critical-speed", "--set", "nonsense"], capsys)
    assert code == 2 and "KEY=VALUE" in err


def test_modes_json(capsys):
    code, out, _ = _run(["modes", "--vehicle", "sun2013_15dof", "--speed", "200", "--json"], capsys)
    assert code == 0
    ms = json.loads(out)
    assert all({"label", "frequency_hz", "damping_ratio"} <= set(m) for m in ms)
    assert any(m["label"] == "carbody lateral" for m in ms)


def test_sweep_and_damping_plot_write_pngs(tmp_path, capsys):
    png = tmp_path / "sweep.png"
    code, out, _ = _run(
        [
            "sweep",
            "--vehicle",
            "single_wheelset_fixed_frame",
            "--param",
            "contact.conicity",
            "--from",
            "0.05",
            "--to",
            "0.3",
            "--points",
            "4",
            "--plot",
            str(png),
            "--json",
            "--per-mode",
        ],
        capsys,
    )
    assert code == 0 and png.stat().st_size > 1000
    data = json.loads(out)
    assert len(data["critical_speed_kmh"]) == 4
    assert data["critical_speed_kmh"][0] > data["critical_speed_kmh"][-1]
    png2 = tmp_path / "damping.png"
    code, out, _ = _run(
        [
            "damping-plot",
            "--vehicle",
            "sun2013_15dof",
            "--from",
            "100",
            "--to",
            "500",
            "--points",
            "12",
            "--plot",
            str(png2),
        ],
        capsys,
    )
    assert code == 0 and png2.stat().st_size > 1000
