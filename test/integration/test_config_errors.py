"""Configuration errors: one clear line on stderr and exit status 2, never a traceback.

Each class of bad input — a start-up parameter out of range or of the wrong type, an
unknown key (with "did you mean" for a near miss), a malformed or missing parameter
file, a malformed vehicle or scenario file, a missing vehicle — is fed to the real
entry points: the node executables where ``ros2 run`` finds them and ``rig_bringup``
as processes of their own, ``rigctl`` through its main() in this process. Every case
must fail before a node steps (rig_sim gets ``startup_timeout_s:=1.0`` so that code
which misses the error ends quickly instead of waiting for peers). The processes run a
few at a time, in this test process's private ROS domain with discovery on loopback
(conftest.py).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rig_common.config_errors import ConfigError, did_you_mean, load_yaml, ros_arguments

REPO = Path(__file__).resolve().parents[2]
TIMEOUT_S = 240  # a fresh kernel cache compiles at import; a loaded machine is slower


def _executable(node: str) -> str:
    pytest.importorskip("rclpy", reason="needs the sourced workspace (./rig test)")
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix("roller_rig")) / "lib" / "roller_rig" / node)


def _node(node: str, *ros_args: str) -> list[str]:
    # rig_sim: give up quickly on missing peers where the error is missed (the old code)
    quick = ["-p", "startup_timeout_s:=1.0"] if node == "rig_sim" else []
    return [_executable(node), "--ros-args", *quick, *ros_args]


def _rigctl(*args: str) -> list[str]:
    return ["rigctl", *args]  # run in this process (rig_cli.main.main), see outcomes


def _bringup(*args: str) -> list[str]:
    return [sys.executable, "-m", "rig_ros.bringup", *args]


def _params_file(folder: Path, name: str, node: str, **values) -> str:
    import yaml

    path = folder / name
    path.write_text(yaml.safe_dump({f"/**/{node}": {"ros__parameters": values}}))
    return str(path)


def _cases(folder: Path) -> dict[str, tuple[list[str], tuple[str, ...]]]:
    """class of error → (command, words its one line must hold)."""
    broken = folder / "broken.yaml"  # a YAML syntax error on line 3
    broken.write_text("name: broken\ncarbody: {mass_kg: 1\nbogie: [\n")
    bad = str(broken)
    missing = str(folder / "missing.yaml")
    unknown = _params_file(folder, "unknown.yaml", "rig_sim", speed_kmhh=300.0)
    alpha = _params_file(folder, "alpha.yaml", "damper_ctrl", alpha=1.5)
    misspelt = _params_file(folder, "misspelt.yaml", "damper_ctrl", strategyy="hybrid")
    too_fast = _params_file(folder, "too_fast.yaml", "rig_sim", speed_kmh=5000.0)
    scenario = folder / "scenario.yaml"
    scenario.write_text("vehicle: no_such_train\nspeeds_kmh: [200]\ncurrents_a: [0]\n")
    return {
        # start-up parameters: out of range, wrong type, unknown (with a suggestion)
        "node_out_of_range": (
            _node("rig_sim", "-p", "speed_kmh:=5000.0"),
            ("rig_sim: ", "-p", "speed_kmh = 5000.0", "above the maximum 600"),
        ),
        "node_out_of_range_in_file": (
            _node("damper_ctrl", "--params-file", alpha),
            ("damper_ctrl: ", alpha, "alpha = 1.5", "maximum"),
        ),
        "node_wrong_type": (
            _node("current_driver", "-p", "time_constant_s:=fast"),
            ("current_driver: ", "time_constant_s = 'fast'", "expected a number"),
        ),
        # an integer for a float parameter is widened (rcl types -p speed_kmh:=300 as an
        # integer): the error is the next parameter's, not a type error on speed_kmh
        "node_integer_for_a_float_is_widened": (
            _node("rig_sim", "-p", "speed_kmh:=300", "-p", "physics_substeps:=0"),
            ("rig_sim: ", "physics_substeps = 0", "below the minimum 1"),
        ),
        "node_unknown_key_command_line": (
            _node("rig_sim", "-p", "speed_kmhh:=300.0"),
            ("speed_kmhh = 300.0", "unknown parameter", "did you mean speed_kmh?"),
        ),
        "node_unknown_key_in_file": (
            _node("rig_sim", "--params-file", unknown),
            (unknown, "speed_kmhh = 300.0", "did you mean speed_kmh?"),
        ),
        "bringup_unknown_key_in_file": (
            _bringup("--params-file", misspelt, "--max-steps", "1"),
            ("rig_bringup: ", misspelt, "strategyy = 'hybrid'", "did you mean strategy?"),
        ),
        "bringup_out_of_range_in_file": (
            _bringup("--params-file", too_fast, "--max-steps", "1"),
            ("rig_bringup: ", too_fast, "speed_kmh = 5000.0", "maximum"),
        ),
        # parameter files: malformed, missing
        "node_malformed_params_file": (
            _node("rig_sim", "--params-file", bad),
            ("rig_sim: ", bad, "not valid YAML", "line 3"),
        ),
        "node_missing_params_file": (
            _node("damper_ctrl", "--params-file", missing),
            ("damper_ctrl: ", missing, "not found"),
        ),
        "bringup_malformed_params_file": (
            _bringup("--params-file", bad),
            ("rig_bringup: ", bad, "not valid YAML", "line 3"),
        ),
        "bringup_missing_params_file": (
            _bringup("--params-file", missing),
            ("rig_bringup: ", missing, "not found"),
        ),
        # vehicle, damper, scenario files: malformed, missing
        "node_malformed_vehicle": (
            _node("rig_sim", "-p", f"vehicle:={bad}"),
            ("rig_sim: ", bad, "not valid YAML", "line 3"),
        ),
        "node_malformed_damper": (
            _node("current_driver", "-p", f"damper:={bad}"),
            ("current_driver: ", bad, "not valid YAML", "line 3"),
        ),
        "rigctl_malformed_vehicle": (
            _rigctl("modes", "--vehicle", bad, "--speed", "200"),
            ("rigctl modes: error: ", bad, "not valid YAML", "line 3"),
        ),
        "rigctl_malformed_damper": (
            _rigctl("damper-loops", "--damper", bad, "--amplitude", "0.01", "--frequency", "1"),
            ("rigctl damper-loops: ", bad, "not valid YAML", "line 3"),
        ),
        "rigctl_malformed_scenario": (
            _rigctl("campaign", bad),
            ("rigctl campaign: error: ", bad, "not valid YAML", "line 3"),
        ),
        "rigctl_missing_scenario": (
            _rigctl("campaign", missing),
            ("rigctl campaign: error: ", missing, "not found"),
        ),
        "rigctl_scenario_with_missing_vehicle": (
            _rigctl("campaign", str(scenario)),
            ("rigctl campaign: error: ", str(scenario), "vehicle = 'no_such_train'"),
        ),
        "node_missing_vehicle": (
            _node("rig_sim", "-p", "vehicle:=no_such_train"),
            ("rig_sim: ", "vehicle = 'no_such_train'", "high_speed_train"),
        ),
        "bringup_missing_vehicle": (
            _bringup("--vehicle", "no_such_train", "--max-steps", "1"),
            ("rig_bringup: ", "vehicle = 'no_such_train'", "high_speed_train"),
        ),
    }


CASES = (
    "node_out_of_range",
    "node_out_of_range_in_file",
    "node_wrong_type",
    "node_integer_for_a_float_is_widened",
    "node_unknown_key_command_line",
    "node_unknown_key_in_file",
    "bringup_unknown_key_in_file",
    "bringup_out_of_range_in_file",
    "node_malformed_params_file",
    "node_missing_params_file",
    "bringup_malformed_params_file",
    "bringup_missing_params_file",
    "node_malformed_vehicle",
    "node_malformed_damper",
    "rigctl_malformed_vehicle",
    "rigctl_malformed_damper",
    "rigctl_malformed_scenario",
    "rigctl_missing_scenario",
    "rigctl_scenario_with_missing_vehicle",
    "node_missing_vehicle",
    "bringup_missing_vehicle",
)


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory) -> dict[str, tuple[int, list[str], tuple[str, ...]]]:
    """Every case run as its own process, a few at a time (each imports the stack: ~4 s of
    CPU on an idle machine), in this test process's private ROS domain (conftest)."""
    from concurrent.futures import ThreadPoolExecutor

    env = dict(os.environ, PYTHONUNBUFFERED="1")
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    cases = _cases(tmp_path_factory.mktemp("config_errors"))
    assert sorted(cases) == sorted(CASES)

    def run(name: str) -> tuple[int, list[str], tuple[str, ...]]:
        command, words = cases[name]
        if command[0] == "rigctl":
            return run_rigctl(command[1:], words)
        try:
            done = subprocess.run(
                command, cwd=REPO, env=env, capture_output=True, text=True, timeout=TIMEOUT_S
            )
        except subprocess.TimeoutExpired as error:
            stderr = error.stderr.decode() if isinstance(error.stderr, bytes) else error.stderr
            return -1, [f"(timed out after {TIMEOUT_S} s)", *(stderr or "").splitlines()], words
        return done.returncode, [ln for ln in done.stderr.splitlines() if ln.strip()], words

    def run_rigctl(argv: list[str], words) -> tuple[int, list[str], tuple[str, ...]]:
        """rigctl in this process (its import is paid once): main()'s code and stderr."""
        import contextlib
        import io
        import traceback

        from rig_cli.main import main

        stderr = io.StringIO()
        with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
            try:
                code = main(argv)
            except BaseException:  # noqa: BLE001 - what a user would see: a traceback, exit 1
                traceback.print_exc()
                code = 1
        return code, [ln for ln in stderr.getvalue().splitlines() if ln.strip()], words

    in_process = {name: run(name) for name in CASES if cases[name][0][0] == "rigctl"}
    others = [name for name in CASES if name not in in_process]
    with ThreadPoolExecutor(max_workers=max(2, len(os.sched_getaffinity(0)))) as pool:
        return {**in_process, **dict(zip(others, pool.map(run, others), strict=True))}


@pytest.mark.parametrize("case", CASES)
def test_one_clear_line_and_exit_2(case, outcomes):
    code, lines, words = outcomes[case]
    assert code == 2, f"exit {code}, stderr:\n" + "\n".join(lines)
    assert len(lines) == 1, f"{len(lines)} lines on stderr:\n" + "\n".join(lines)
    for word in words:
        assert word in lines[0], f"{word!r} not in {lines[0]!r}"
    assert "Traceback" not in lines[0]


# ---------------------------------------------------------------- the shared pieces


def test_load_yaml_names_file_line_and_problem(tmp_path):
    bad_yaml = tmp_path / "broken.yaml"
    bad_yaml.write_text("name: broken\ncarbody: {mass_kg: 1\nbogie: [\n")
    with pytest.raises(ConfigError) as error:
        load_yaml(bad_yaml, "vehicle")
    assert str(error.value).startswith(f"{bad_yaml}: not valid YAML (vehicle): line 3")
    assert "\n" not in str(error.value)
    with pytest.raises(ConfigError, match="vehicle file not found"):
        load_yaml(tmp_path / "nope.yaml", "vehicle")


def test_did_you_mean_only_for_near_misses():
    assert did_you_mean("speed_kmhh", ["speed_kmh", "mode"]) == "; did you mean speed_kmh?"
    assert did_you_mean("colour", ["speed_kmh", "mode"]) == ""
    assert did_you_mean("speed", ["seeds", "speeds_kmh"]) == "; did you mean speeds_kmh?"


def test_ros_arguments_finds_overrides_and_parameter_files():
    argv = ["rig_sim", "--ros-args", "-r", "__ns:=/x", "-p", "a:=1", "--params-file", "f.yaml"]
    argv += ["--param", "rig_sim:b:=2", "--", "-p", "c:=3"]
    assert ros_arguments(argv) == ({"a": "a:=1", "b": "rig_sim:b:=2"}, ["f.yaml"])
