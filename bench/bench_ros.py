"""ROS loop benchmarks (issues 5 and 8), each with its baseline measured in the same run.

    python -m bench.bench_ros [--steps 3000] [--repeats 3] [--duration 60] [--skip-realtime]

1. Lock-step: steps per second of the three-process loop (the installed executables,
   default vehicle, four MR dampers, default parameters: nobody subscribes /rig/state),
   beside the raw rclpy floor: three relay processes passing the same message types over
   the same three hops with the same QoS and the same executor. The ratio says what our
   code adds to what rclpy itself costs. Floor and loop alternate ``--repeats`` times;
   the medians are reported. Both run on the nodes' executor (the subscription lane,
   ``RIG_EXECUTOR=lane``) and, once, both on rclpy's SingleThreadedExecutor
   (``RIG_EXECUTOR=rclpy``) for comparison. Where the time goes: the marginal CPU per
   step of each process (rig_sim, damper_ctrl, current_driver) beside the relay that
   stands in its place (issue 18, item 4), from each child's own rusage (wait4).
2. Real time at 500 Hz and 1 kHz: deadline misses, step+publish p99 and period error
   (p50/p99/max) of rig_sim's own steps over ``--duration`` seconds, with the controller
   and driver up, beside two baselines run just before it with the same rate,
   scheduling and CPUs: the raw rclpy relay ring paced like rig_sim (prebuilt messages,
   no physics, no control: what rclpy itself manages at that rate) and the machine's
   pacing floor (a bare thread on the same RealtimeSchedule, doing nothing but wake on
   time), with the ratios to the ring and their targets (issue 18, item 3). Both rates
   with the defaults (SCHED_FIFO 50, rig_sim confined to one CPU), then 1 kHz as a
   machine without the FIFO privilege runs: normal scheduling unpinned, and rig_sim on
   one CPU with damper_ctrl and current_driver on another. At 1 kHz default two ring
   variants run beside it (bench/ros_relay.py): with the loop's six deliveries per step
   (``--fan-out``), and with rig_sim's physics and message sizes too (``--like-loop``):
   what is left between the latter and the loop is our nodes' own structure.
3. Per hop (issue 18, item 4): one lock-step and one 1 kHz default run of the loop and of
   the ring, with the subscription lane's hop probe (rig_ros_common/hop_timing.py): for
   the input each node answers, publish → reception (delivery), reception → take (wait)
   and take → return (callback, with the node's own publish), p50 and p99, beside the
   relay in its place.
Every participant uses its own ROS_DOMAIN_ID and loopback-only discovery.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from bench.child_cpu import reap_with_cpu, run_with_cpu
from rig_common.resources import config_dir
from rig_loop.composition import node_parameters
from rig_ros.bringup import write_parameter_file
from rig_ros.ros_domains import release_domain_id, reserve_domain_id
from rig_ros_common import hop_timing

NODES = ("rig_sim", "damper_ctrl", "current_driver")


REPO = Path(__file__).resolve().parent.parent


def _env(domain_id: int, executor: str = "lane") -> dict[str, str]:
    env = dict(
        os.environ,
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        PYTHONUNBUFFERED="1",
        RIG_EXECUTOR=executor,
    )
    return env


def _reap(process: subprocess.Popen, cpu: dict[str, float], name: str, timeout_s=15.0) -> None:
    """Wait for ``process`` (killed after ``timeout_s``) and add its own CPU seconds to
    ``cpu[name]`` (bench/child_cpu.py)."""
    cpu[name] = cpu.get(name, 0.0) + reap_with_cpu(process, timeout_s)


RING = (  # (in type, in topic, out type, out topic) of each hop after the origin
    ("RigSensors", "/b/sensors", "DamperCurrent", "/b/cmd"),
    ("DamperCurrent", "/b/cmd", "DamperForce", "/b/force"),
)


def _relay_ring(
    origin_args: list[str],
    executor: str,
    cpus=("", "", ""),
    timeout_s=600.0,
    cpu=None,
    variant: tuple[str, ...] = (),
):
    """Run the origin (publishes /b/sensors, takes /b/force) and the two relays; its stdout.
    ``cpus``: the processes' CPU lists, in rig_sim, damper_ctrl, current_driver order;
    ``cpu``: a dict that receives each process's CPU seconds, under the node it stands for;
    ``variant``: bench/ros_relay.py's options (``--fan-out``, ``--like-loop``)."""
    cpu = {} if cpu is None else cpu
    domain_id = reserve_domain_id(150, 200)
    relay = [sys.executable, "-m", "bench.ros_relay", *variant]
    relays: list[subprocess.Popen] = []
    try:
        env = _env(domain_id, executor)
        relays = [
            subprocess.Popen([*relay, *hop, "--cpus", cpu_list], env=env, cwd=REPO)
            for hop, cpu_list in zip(RING, cpus[1:], strict=True)
        ]
        origin = [*relay, "DamperForce", "/b/force", "RigSensors", "/b/sensors"]
        out, _code, cpu["rig_sim"] = run_with_cpu(
            [*origin, "--cpus", cpus[0], *origin_args], timeout_s, env=env, cwd=REPO
        )
    finally:  # also after a timeout: no relay outlives its domain ID
        for process in relays:
            process.terminate()
        for name, process in zip(NODES[1:], relays, strict=True):
            _reap(process, cpu, name, timeout_s=10)
        release_domain_id(domain_id)
    return out


def raw_floor(steps: int, executor: str = "lane", cpu=None) -> float:
    """Round trips per second of three bare relays over the loop's three hops (``cpu``:
    receives each relay's CPU seconds, under the node whose hop it relays)."""
    out = _relay_ring(["--origin", str(steps)], executor, cpu=cpu)
    match = re.search(r"= ([\d.]+) steps/s", out)
    if not match:
        raise RuntimeError(f"raw floor failed: {out[-2000:]}")
    return float(match.group(1))


def raw_realtime_floor(
    rate_hz: float, duration_s: float, priority: int, cpus, variant: tuple[str, ...] = ()
) -> str:
    """Realtime's raw rclpy floor: the relay ring's origin paced like rig_sim's stepping
    thread (same schedule, scheduling and pinning), publishing prebuilt messages
    (``variant`` ``("--fan-out",)``: with the loop's six deliveries per step; with
    ``"--like-loop"`` too: and rig_sim's work and message sizes, bench/ros_relay.py)."""
    steps = int(duration_s * rate_hz)
    args = ["--origin", str(steps), "--rate-hz", str(rate_hz), "--priority", str(priority)]
    out = _relay_ring(args, "lane", cpus, timeout_s=duration_s * 3 + 120, variant=variant)
    line = next((ln for ln in out.splitlines() if ln.startswith("realtime:")), None)
    if line is None:
        raise RuntimeError(f"raw realtime floor failed: {out[-2000:]}")
    return line


def run_loop(overrides: dict, timeout_s: float, executor: str = "lane", cpu=None) -> str:
    """Run the three installed executables until rig_sim's max_steps; its timing line
    (``cpu``: receives each node's CPU seconds, start-up and shutdown included)."""
    cpu = {} if cpu is None else cpu
    from ament_index_python.packages import get_package_prefix

    lib = Path(get_package_prefix("roller_rig")) / "lib" / "roller_rig"
    mode = overrides["rig_sim"].get("mode", "lockstep")
    values = node_parameters(config_dir() / "rig.yaml", mode=mode, extra=overrides)
    domain_id = reserve_domain_id(150, 200)
    with tempfile.TemporaryDirectory() as workdir:
        params = write_parameter_file(values, Path(workdir) / "bench.yaml")
        args = ["--ros-args", "-r", "__ns:=/rig", "--params-file", str(params)]
        env = _env(domain_id, executor)
        peers = [subprocess.Popen([str(lib / n), *args], env=env) for n in NODES[1:]]
        try:
            out, code, cpu["rig_sim"] = run_with_cpu(
                [str(lib / "rig_sim"), *args], timeout_s, env=env
            )
        finally:
            for peer in peers:
                peer.terminate()
            for name, peer in zip(NODES[1:], peers, strict=True):
                _reap(peer, cpu, name)
            release_domain_id(domain_id)
    line = next(
        (ln for ln in out.splitlines() if "lockstep:" in ln or "realtime:" in ln),
        None,
    )
    if line is None:
        raise RuntimeError(f"rig_sim printed no timing line (exit {code}): {out[-2000:]}")
    return line.split("]: ", 1)[-1]


def pacing_floor(rate_hz: float, duration_s: float, priority: int, cpus: str = "") -> str:
    """The machine's own real-time floor: a bare thread (no ROS, no physics) with rig_sim's
    scheduling and CPUs, paced and counted by the same RealtimeSchedule (in a fresh
    process)."""
    code = (
        "import os, sys, time\n"
        "from rig_common.parameter_spec import parse_cpu_list\n"
        f"cpus = parse_cpu_list({cpus!r})\n"
        "if cpus:\n"
        "    os.sched_setaffinity(0, cpus)\n"
        "from rig_sim.core.rig_station import RealtimeSchedule\n"
        "from rig_sim.node import realtime_scheduling\n"
        f"print(realtime_scheduling({priority}))\n"
        f"period, n = {1.0 / rate_hz!r}, {int(duration_s * rate_hz)}\n"
        "start = time.monotonic()\n"
        "s = RealtimeSchedule(period, start)\n"
        "while s.steps < n:\n"
        "    s.sleep_until_due()\n"
        "    t = time.monotonic()\n"
        "    s.record(t, time.monotonic())\n"
        f"print(s.summary({rate_hz!r}))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=duration_s * 3 + 60,
    )
    line = next((ln for ln in out.stdout.splitlines() if ln.startswith("realtime:")), None)
    if line is None:
        raise RuntimeError(f"pacing floor failed: {out.stdout} {out.stderr[-2000:]}")
    return line


def _lockstep_rate(steps: int, executor: str, cpu=None) -> float:
    overrides = {"rig_sim": {"max_steps": steps}}
    line = run_loop(overrides, timeout_s=600, executor=executor, cpu=cpu)
    return float(re.search(r"= ([\d.]+) steps/s", line).group(1))


def _cpu_per_step_row(
    steps: int, short: int, ours: list[dict], floor: list[dict], ours_short: dict, floor_short: dict
) -> tuple[str, str, str]:
    """Marginal CPU per loop step of each process, ours against the relay in its place:
    (CPU of the ``steps`` runs, median over the repeats, minus CPU of one ``short`` run)
    / (steps - short), so start-up and shutdown cancel."""

    def per_step(runs: list[dict], short_run: dict, node: str) -> float:
        return (_median([run[node] for run in runs]) - short_run[node]) / (steps - short) * 1e6

    value = " / ".join(f"{per_step(ours, ours_short, node):.0f}" for node in NODES)
    base = " / ".join(f"{per_step(floor, floor_short, node):.0f}" for node in NODES)
    return (
        f"ROS lock-step: CPU per step of {' / '.join(NODES)} [us]",
        value,
        f"{base} the raw relay in each one's place (origin / relay / relay); marginal: "
        f"{steps}-step runs minus a {short}-step run",
    )


FAN_OUT, LIKE_LOOP = ("--fan-out",), ("--fan-out", "--like-loop")
HOP_INPUTS = {  # node: (the input it answers, ours under /rig, the relay's in its place)
    "rig_sim": ("/rig/damper_force", "/b/force"),
    "damper_ctrl": ("/rig/sensors", "/b/sensors"),
    "current_driver": ("/rig/damper_current_cmd", "/b/cmd"),
}
RELAY_PLACE = {
    "relay_b_sensors": "rig_sim",
    "relay_b_cmd": "damper_ctrl",
    "relay_b_force": "current_driver",
}


@contextlib.contextmanager
def probing_hops(directory: Path):
    """Processes started inside run with the lane's hop probe writing to ``directory``."""
    os.environ[hop_timing.ENV] = str(directory)
    try:
        yield directory
    finally:
        del os.environ[hop_timing.ENV]


def _stages(summary: dict, statistic: str) -> str:
    return " / ".join(f"{summary[stage][statistic]:.0f}" for stage in hop_timing.STAGES)


def hop_rows(label: str, ours_dir: Path, ring_dir: Path) -> list[tuple[str, str, str]]:
    """Per hop into each node (issue 18, item 4): p50 of delivery / wait / callback of
    the input it answers, ours beside the relay in its place (bench/ros_relay.py, same run
    set-up), with the p99s and the other topics the node takes per step."""
    ours = hop_timing.read_probes(ours_dir)
    ring = {RELAY_PLACE[name]: topics for name, topics in hop_timing.read_probes(ring_dir).items()}
    rows = []
    for node, (topic, relay_topic) in HOP_INPUTS.items():
        mine, relay = ours[node][topic], ring[node][relay_topic]
        others = ", ".join(
            f"{other} x{summary['count'] / mine['count']:.1f} "
            f"(callback {summary['callback']['p50_us']:.0f})"
            for other, summary in ours[node].items()
            if other != topic
        )
        rows.append(
            (
                f"{label}: hop into {node} ({topic}) p50 delivery / wait / callback [us]",
                _stages(mine, "p50_us"),
                f"relay in its place {_stages(relay, 'p50_us')}; p99 {_stages(mine, 'p99_us')} "
                f"(relay {_stages(relay, 'p99_us')})"
                + (f"; {node} also takes per message: {others}" if others else ""),
            )
        )
    return rows


def _median(values: list[float]) -> float:
    ordered = sorted(values)
    return ordered[len(ordered) // 2]


def _step_counts(text: str) -> tuple[int, float, tuple[str, str, str], str]:
    """(misses, their %, period error p50/p99/max, step+publish p99) of a timing line."""
    misses = re.search(r"deadline misses (\d+) \(([\d.]+) %\)", text)
    errors = re.search(r"p50 ([\d.]+) ms p99 ([\d.]+) ms max ([\d.]+) ms", text)
    publish = re.search(r"step\+publish p50 [\d.]+ ms p99 ([\d.]+) ms", text)
    return int(misses.group(1)), float(misses.group(2)), errors.groups(), publish.group(1)


def miss_ratio(ours: int, ring: int) -> float:
    """Our deadline misses over the ring's, each counted as at least one (a 60 s run at
    1 kHz resolves one miss in 60 000: two clean runs compare as equal, 1.0)."""
    return max(ours, 1) / max(ring, 1)


RING_VARIANTS = {  # bench/ros_relay.py options: what the ring then carries and does
    FAN_OUT: "ring with the loop's six deliveries per step",
    LIKE_LOOP: "with rig_sim's physics and message sizes too",
}


def _realtime_rows(
    rate_hz: int,
    how: str,
    duration_s: float,
    line: str,
    ring: str,
    floor: str,
    target: str,
    variant_rings: dict[tuple[str, ...], str] | None = None,
):
    """The misses row and the step+publish row of one real-time configuration
    (``variant_rings``: timing lines of the ring variants run beside it, RING_VARIANTS)."""
    (misses, pct, errors, publish), (r_misses, r_pct, r_errors, r_publish), floor_counts = map(
        _step_counts, (line, ring, floor)
    )
    ratio = miss_ratio(misses, r_misses)
    publish_ratio = float(publish) / float(r_publish)
    variants = ""
    for variant, variant_line in (variant_rings or {}).items():
        v_misses, _pct, _errors, v_publish = _step_counts(variant_line)
        variants += (
            f"; {RING_VARIANTS[variant]} {v_publish} (ratio "
            f"{float(publish) / float(v_publish):.2f}), {v_misses} misses"
        )
    return [
        (
            f"ROS real time {rate_hz} Hz{how}, {duration_s:.0f} s: deadline misses",
            f"{misses} ({pct:.3f} %)",
            f"raw rclpy relay ring {r_misses} ({r_pct:.3f} %): ratio {ratio:.2f}"
            f"{f', target <= {target}' if target else ''}; machine pacing floor "
            f"{floor_counts[0]} ({floor_counts[1]:.3f} %)",
        ),
        (
            f"ROS real time {rate_hz} Hz{how}: step+publish p99 [ms]",
            publish,
            f"raw ring {r_publish}: ratio {publish_ratio:.1f}"
            f"{', target <= 2' if target else ''}{variants}; period error p50 / p99 / max "
            f"{' / '.join(errors)} (ring {' / '.join(r_errors)})",
        ),
    ]


def realtime_configurations() -> list[tuple[int, dict, tuple[int, tuple[str, str, str]], str, str]]:
    """(rate, rig_sim's overrides, the ring's (SCHED_FIFO priority, CPUs of rig_sim /
    damper_ctrl / current_driver), label, miss-ratio target): the defaults at 500 Hz and
    1 kHz (SCHED_FIFO 50, rig_sim confined to one CPU: rig_station.stepping_placement; the
    ring and the pacing floor get the same placement), then the two set-ups without the
    FIFO privilege at 1 kHz: normal scheduling unpinned (the default until issue 18) and
    rig_sim on one CPU with the peers on another."""
    from rig_sim.core.rig_station import PARAMETERS, stepping_placement

    usable = sorted(os.sched_getaffinity(0))
    priority = next(spec.default for spec in PARAMETERS if spec.name == "realtime_priority")
    placed = stepping_placement(priority, "", usable, 1)
    default_ring = (priority if placed.fifo else 0, (placed.confine_to, "", ""))
    default_how = (
        f", default (SCHED_FIFO {priority}, rig_sim on CPU {placed.confine_to})"
        if placed.fifo
        else f", default ({placed.note})"
    )
    configurations = [
        (500, {}, default_ring, default_how, "1.2"),
        (1000, {}, default_ring, default_how, "1.2"),
        (1000, {"realtime_priority": 0}, (0, ("", "", "")), ", realtime_priority 0 (normal)", ""),
    ]
    if len(usable) >= 2:
        rig, peers = str(usable[0]), str(usable[-1])
        pinned = {"realtime_priority": 0, "cpu_affinity": rig}
        how = f", realtime_priority 0, rig_sim on CPU {rig}, peers on CPU {peers}"
        configurations.append((1000, pinned, (0, (rig, peers, peers)), how, ""))
    return configurations


def measure(
    steps: int = 3000, duration_s: float = 60.0, realtime: bool = True, repeats: int = 3
) -> list[tuple[str, str, str]]:
    """Rows (figure, value, baseline measured in the same run) for the README table."""
    floors, ours = [], []
    floor_cpu: list[dict] = []
    our_cpu: list[dict] = []
    for _ in range(repeats):  # alternate, so a load change hits both alike
        floor_cpu.append({})
        our_cpu.append({})
        floors.append(raw_floor(steps, "lane", floor_cpu[-1]))
        ours.append(_lockstep_rate(steps, "lane", our_cpu[-1]))
    short, floor_short, our_short = steps // 5, {}, {}
    raw_floor(short, "lane", floor_short)
    _lockstep_rate(short, "lane", our_short)
    floor, rate = _median(floors), _median(ours)
    ratios = [o / f for o, f in zip(ours, floors, strict=True)]
    rclpy_floor, rclpy_rate = raw_floor(steps, "rclpy"), _lockstep_rate(steps, "rclpy")
    rows = [
        (
            "ROS lock-step loop, 3 processes [steps/s]",
            f"{rate:.0f}",
            f"{floor:.0f} raw rclpy relay floor, same hops and executor (ratio "
            f"{rate / floor:.2f}, target >= 0.6; medians of {repeats}, ratios "
            f"{min(ratios):.2f}-{max(ratios):.2f})",
        ),
        (
            "same, both on rclpy's SingleThreadedExecutor [steps/s]",
            f"{rclpy_rate:.0f}",
            f"{rclpy_floor:.0f} floor (ratio {rclpy_rate / rclpy_floor:.2f})",
        ),
        _cpu_per_step_row(steps, short, our_cpu, floor_cpu, our_short, floor_short),
    ]
    rows += _probed_hop_rows(
        "ROS lock-step", lambda: raw_floor(steps), lambda: _lockstep_rate(steps, "lane")
    )
    if realtime:
        for rate_hz, rig_overrides, (priority, cpus), how, target in realtime_configurations():
            floor_line = pacing_floor(rate_hz, duration_s, priority, cpus[0])
            ring_line = raw_realtime_floor(rate_hz, duration_s, priority, cpus)
            judged = target and rate_hz == 1000  # the default at 1 kHz: where the gap is judged
            variant_rings = {}
            if judged:
                variant_rings = {
                    variant: raw_realtime_floor(rate_hz, duration_s, priority, cpus, variant)
                    for variant in RING_VARIANTS
                }
            line = _realtime_loop(rate_hz, duration_s, rig_overrides, cpus)
            print(
                f"  ({rate_hz} Hz{how}: {line})\n  (raw ring: {ring_line})\n"
                f"  (pacing floor: {floor_line})"
                + "".join(f"\n  ({RING_VARIANTS[v]}: {ln})" for v, ln in variant_rings.items()),
                flush=True,
            )
            rows += _realtime_rows(
                rate_hz, how, duration_s, line, ring_line, floor_line, target, variant_rings
            )
            if judged:
                rows += _realtime_hop_rows(rate_hz, duration_s / 3, rig_overrides, priority, cpus)
    return rows


def _realtime_loop(rate_hz: int, duration_s: float, rig_overrides: dict, cpus) -> str:
    """rig_sim's timing line of a real-time run of the three nodes (``cpus``: rig_sim's,
    damper_ctrl's, current_driver's CPU lists; rig_sim's goes in ``rig_overrides``)."""
    period = 1.0 / rate_hz
    peer_cpus = {"damper_ctrl": cpus[1], "current_driver": cpus[2]}
    rig = {"mode": "realtime", "control_period_s": period, "max_steps": int(duration_s * rate_hz)}
    peers = {
        node: {"control_period_s": period} | ({"cpu_affinity": cpu} if cpu else {})
        for node, cpu in peer_cpus.items()
    }
    return run_loop({"rig_sim": rig | rig_overrides, **peers}, timeout_s=duration_s * 3 + 120)


def _realtime_hop_rows(rate_hz, duration_s, rig_overrides, priority, cpus) -> list:
    """The hop rows of a real-time configuration: one probed ring and loop run each."""
    return _probed_hop_rows(
        f"ROS real time {rate_hz} Hz, default, {duration_s:.0f} s",
        lambda: raw_realtime_floor(rate_hz, duration_s, priority, cpus),
        lambda: _realtime_loop(rate_hz, duration_s, rig_overrides, cpus),
    )


def _probed_hop_rows(label: str, run_ring, run_ours) -> list:
    """:func:`hop_rows` of one probed ring run and one probed loop run (in that order)."""
    with tempfile.TemporaryDirectory() as ours_dir, tempfile.TemporaryDirectory() as ring_dir:
        with probing_hops(Path(ring_dir)):
            run_ring()
        with probing_hops(Path(ours_dir)):
            run_ours()
        return hop_rows(label, Path(ours_dir), Path(ring_dir))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=3000, help="lock-step steps")
    parser.add_argument("--repeats", type=int, default=3, help="lock-step floor/loop pairs")
    parser.add_argument("--duration", type=float, default=60.0, help="real-time run [s]")
    parser.add_argument("--skip-realtime", action="store_true")
    args = parser.parse_args(argv)
    rows = measure(args.steps, args.duration, not args.skip_realtime, args.repeats)
    for figure, value, baseline in rows:
        print(f"  {figure}: {value}   (baseline: {baseline})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
