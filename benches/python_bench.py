#!/usr/bin/env python3
"""Speed of the Python package, measured from Python (a latency binary's counterpart for the bindings).

    python benches/python_bench.py [--states N] [--ticks N] [--json FILE]

* Batched forward kinematics: states per second of `Robot.position`, `Robot.pose` and `Robot.jacobian` over N
  random in-limit states of each shipped robot (median of 5 repeats, one thread: the batch loop is one core).
* The controller tick from Python: median and p99 of `Controller.tick_into` (no allocation) and of
  `Controller.tick` (returns new arrays), against the tick time the controller itself measures inside Rust
  (the telemetry field `tick_time`) in the same run: the difference is the cost of crossing into Python.

Run it on an idle machine; it states the machine it ran on.
"""

import argparse
import json
import os
import pathlib
import platform
import statistics
import time

import numpy as np

import wholearm as wa

ROOT = pathlib.Path(__file__).resolve().parents[1]


def rate(f, count, repeats=5):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return count / statistics.median(times)


def tick_times(robot, ticks):
    ctl = wa.Controller(robot)
    q = robot.home_actuators()
    out = np.zeros(robot.n_actuators)
    diag = np.zeros(len(wa.TELEMETRY_FIELDS))
    at = wa.TELEMETRY_FIELDS.index("tick_time")
    lengths = robot.length_limits[:, 1].sum()
    command = wa.Command.position([0.3 * lengths, 0.1 * lengths, 0.7 * lengths])
    obstacles = wa.Obstacles()
    obstacles.add_sphere(0.05, [0.15 * lengths, 0.0, 0.6 * lengths])
    into, inside, alloc = [], [], []
    for k in range(ticks):
        t = time.perf_counter_ns()
        ctl.tick_into(q, 0.002, out, diag, command, obstacles)
        into.append((time.perf_counter_ns() - t) / 1e3)
        inside.append(diag[at] * 1e6)
        t = time.perf_counter_ns()
        rates, _, _ = ctl.tick(q, 0.002, command, obstacles)
        alloc.append((time.perf_counter_ns() - t) / 1e3)
        q += 0.002 * out
        if k % 2000 == 1999:
            q = robot.home_actuators()
    pct = lambda v, p: float(np.percentile(v, p))
    return {
        "tick_into_us": {"p50": pct(into, 50), "p99": pct(into, 99)},
        "tick_us": {"p50": pct(alloc, 50), "p99": pct(alloc, 99)},
        "inside_rust_us": {"p50": pct(inside, 50), "p99": pct(inside, 99)},
        "python_overhead_p50_us": pct(into, 50) - pct(inside, 50),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--states", type=int, default=1_000_000)
    parser.add_argument("--ticks", type=int, default=10_000)
    parser.add_argument("--json")
    args = parser.parse_args()
    result = {
        "machine": f"{platform.node()} {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "wholearm": f"{wa.__version__} {wa.BUILD_COMMIT}",
        "states": args.states,
        "ticks": args.ticks,
        "robots": {},
    }
    for name in ["air-octor", "octarm", "octarm4"]:
        robot = wa.Robot.from_file(ROOT / "scenarios" / "robots" / f"{name}.toml")
        _, q = robot.sample(args.states, curvature=0.8)
        jq = q[: args.states // 10]
        row = {
            "position_states_per_s": rate(lambda: robot.position(q), len(q)),
            "pose_states_per_s": rate(lambda: robot.pose(q), len(q)),
            "jacobian_states_per_s": rate(lambda: robot.jacobian(jq), len(jq)),
        }
        row.update(tick_times(robot, args.ticks))
        result["robots"][name] = row
        print(
            f"{name:10} position {row['position_states_per_s'] / 1e6:5.2f} M/s  pose {row['pose_states_per_s'] / 1e6:5.2f} M/s  "
            f"jacobian {row['jacobian_states_per_s'] / 1e6:5.2f} M/s  tick_into p50 {row['tick_into_us']['p50']:6.1f} µs "
            f"(inside Rust {row['inside_rust_us']['p50']:6.1f}, tick {row['tick_us']['p50']:6.1f})",
            flush=True,
        )
    print(result["machine"])
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
