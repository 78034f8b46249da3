"""rigctl damper-loops / yaw-damper-test via the register() contract."""

from __future__ import annotations

import argparse

import pytest

from rig_cli import damper as cli_damper


def _run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="rigctl")
    cli_damper.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def test_damper_loops_prints_and_plots(tmp_path, capsys):
    png = tmp_path / "loops.png"
    rc = _run(
        ["damper-loops", "--damper", "spencer1997", "--amplitude", "0.015",
         "--frequency", "2.5", "--current", "0,2.25", "--plot", str(png)]
    )  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 0 and png.stat().st_size > 10_000
    assert "peak |F| (N)" in out and "2.250" in out


def test_damper_loops_rejects_out_of_range_current(capsys):
    assert _run(["damper-loops", "--current", "2.0"]) == 2
    assert "[0, 1.5]" in capsys.readouterr().err


def test_yaw_damper_test_prints_rk(tmp_path, capsys):
    png = tmp_path / "yaw.png"
    rc = _run(["yaw-damper-test", "--damper", "yaw_fss", "--amplitude", "0.001",
               "--frequencies", "1,10", "--plot", str(png)])  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 0 and png.is_file()
    assert "R_K = K(10 Hz)/K(1 Hz) = 4.3" in out


def test_bad_number_is_an_argparse_error():
    with pytest.raises(SystemExit):
        _run(["damper-loops", "--amplitude", "-1"])
