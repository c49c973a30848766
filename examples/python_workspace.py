#!/usr/bin/env python3
"""A workspace study and a scenario run from Python, without a notebook.

    python examples/python_workspace.py [--states N] [--out DIR]

1. Loads a robot file, draws N random states it can take (`Robot.sample`: shapes within the curvature and length
   limits whose actuator values are inside their travel), places their tips in one batched call, and reports the
   reachable workspace's extent.
2. Runs a shipped scenario with its log, reads the controller's channel back and reports the tip error.
3. With matplotlib installed, plots both (DIR/workspace.png, DIR/tip-error.png); without it, prints only.
"""

import argparse
import pathlib
import time

import numpy as np

import wholearm as wa

ROOT = pathlib.Path(__file__).resolve().parents[1]


def workspace(robot: wa.Robot, count: int, seed: int = 0):
    """Tip positions of `count` random states the robot can take (shapes uniform within the shape limits, kept
    where the actuators reach them)."""
    shapes, q = robot.sample(count, seed=seed)
    return robot.position(q)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default=str(ROOT / "scenarios/robots/octarm.toml"))
    parser.add_argument("--scenario", default=str(ROOT / "scenarios/reach-pillar.toml"))
    parser.add_argument("--states", type=int, default=200_000)
    parser.add_argument("--out", default=str(ROOT / "results/python-example"))
    args = parser.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    robot = wa.Robot.from_file(args.robot)
    start = time.perf_counter()
    tips = workspace(robot, args.states)
    took = time.perf_counter() - start
    print(f"{robot}: {len(tips)} random states within the actuator limits, drawn and placed in {took:.2f} s")
    print(f"  workspace: x [{tips[:, 0].min():.3f}, {tips[:, 0].max():.3f}] m, "
          f"z [{tips[:, 2].min():.3f}, {tips[:, 2].max():.3f}] m, farthest {np.linalg.norm(tips, axis=1).max():.3f} m")

    scenario = wa.Scenario.load(args.scenario)
    log_path = out / "run.mcap"
    summary = wa.run(scenario, log=log_path)
    state = wa.read_log(log_path).controller()
    t, error = state["log_time"], state["position_error"]
    print(f"{scenario.name}: {summary.verdict}; tip error {error[0]:.3f} m at the start, {error[-1]:.2e} m at the end "
          f"({len(t)} ticks, {summary.speedup:.0f}x real time)")

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no plots")
        return
    fig, ax = plt.subplots(figsize=(5, 5))
    radial = np.hypot(tips[:, 0], tips[:, 1])
    ax.scatter(radial, tips[:, 2], s=0.2, alpha=0.3)
    ax.set(xlabel="radial distance from the base axis (m)", ylabel="z (m)", title=f"{robot.name}: reachable tips")
    ax.set_aspect("equal")
    fig.savefig(out / "workspace.png", dpi=120, bbox_inches="tight")
    fig, ax = plt.subplots(figsize=(6, 3))
    ax.semilogy(t - t[0], np.maximum(error, 1e-9))
    ax.set(xlabel="time (s)", ylabel="tip position error (m)", title=scenario.name)
    fig.savefig(out / "tip-error.png", dpi=120, bbox_inches="tight")
    print(f"plots: {out / 'workspace.png'}, {out / 'tip-error.png'}")


if __name__ == "__main__":
    main()
