"""Scenarios, plans, runs, sweeps and logs from Python: the same runs as the command line, summaries and reports
as records with to_dict(), logs read back as numpy arrays, and hostile files refused naming file, line, field
and value."""

import json

import numpy as np
import pytest

import wholearm as wa


def test_a_run_passes_and_its_summary_is_a_record(scenarios):
    s = wa.Scenario.load(scenarios / "reach-pillar.toml")
    assert (s.name, s.task, s.expect, s.robot.name) == ("reach-pillar", "reach", "pass", "air-octor")
    summary = wa.run(s)
    assert summary.passed and summary.verdict == "pass" and summary["outcome"] == "pass"
    assert summary.max_penetration <= 0.001
    d = summary.to_dict()
    assert json.loads(json.dumps(d)) == d
    assert {c["name"] for c in d["criteria"]} >= {"final_position_error", "max_penetration"}
    with pytest.raises(AttributeError, match="no field"):
        summary.no_such_field


def test_an_unreachable_target_is_the_expected_failure(scenarios):
    summary = wa.run(scenarios / "reach-unreachable.toml")
    assert (summary.outcome, summary.verdict, summary.unexpected) == ("fail", "expected failure", False)


def test_a_logged_run_reads_back_as_arrays(scenarios, tmp_path):
    s = wa.Scenario.load(scenarios / "reach-pillar.toml")
    path = tmp_path / "run.mcap"
    summary = wa.run(s, log=path)
    log = wa.read_log(path)
    assert log.finished and log.truncated is None and log.bytes == path.stat().st_size
    assert "/controller/state" in log.topics
    state = log.controller()
    ticks = round(s.duration * s.rate)
    # Every tick logged, nothing dropped.
    assert len(state["log_time"]) == ticks == log.topics["/controller/state"][1] == summary.ticks
    assert state["position_error"].shape == (ticks,)
    assert np.all(np.diff(state["log_time"]) > 0)
    final = state["position_error"][-1]
    tip_error = next(c for c in summary.criteria if c["name"] == "final_position_error")["value"]
    assert abs(final - tip_error) < 0.002, (final, tip_error)
    with pytest.raises(wa.LogError, match="no topic"):
        log.channel("/nope")
    with pytest.raises(wa.LogError, match="not an MCAP file"):
        wa.read_log(s.path)


def test_a_plan_drives_a_python_loop_to_the_target(scenarios):
    s = wa.Scenario.load(scenarios / "reach-pillar.toml")
    plan = s.plan()
    assert plan.phase == "reach" and plan.search is None
    robot = s.robot
    ctl = wa.Controller(robot, {"collision": {"safe_distance": 0.01}})
    obstacles = s.obstacles()
    assert len(obstacles) == 1
    command = wa.Command()
    q = s.start
    dt = 1.0 / s.rate
    for k in range(int(s.duration * s.rate)):
        plan.update(k * dt, q, command)
        rates, _, diag = ctl.tick(q, dt, command, obstacles)
        q = q + dt * rates
    target = np.array([0.432, 0.0, 0.435]) - s.base[:3, 3]
    assert np.linalg.norm(robot.position(q) - target) < 0.005


def test_a_grasp_too_large_to_wrap_is_refused_before_moving(scenarios):
    text = (scenarios / "grasp-cylinder.toml").read_text().replace("radius = 0.09", "radius = 0.6", 1)
    s = wa.Scenario.from_toml(text, scenarios / "grasp-cylinder.toml")
    with pytest.raises(wa.CannotDo, match="cannot grasp") as e:
        s.plan()
    assert "too large" in e.value.reason
    plan = wa.Scenario.load(scenarios / "grasp-cylinder.toml").plan()
    assert plan.phase == "approach" and plan.search["violation"] <= 1e-3


def test_hostile_files_name_file_line_field_and_value(scenarios, tmp_path):
    text = (scenarios / "reach-pillar.toml").read_text().replace("rate = 500.0", "rate = -3.0")
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('robot = "robots/air-octor.toml"', f'robot = "{scenarios}/robots/air-octor.toml"'))
    with pytest.raises(wa.InputFileError) as e:
        wa.Scenario.load(bad)
    assert e.value.path == str(bad) and e.value.field == "rate" and e.value.value == "-3.0" and e.value.line == 8
    assert str(bad) in str(e.value) and "rate = -3.0" in str(e.value)
    with pytest.raises(wa.InputFileError, match="cannot read the file") as e:
        wa.Scenario.load(tmp_path / "missing.toml")
    assert e.value.field is None
    with pytest.raises(wa.InputFileError, match=r"<mine>:\d+:\d+"):
        wa.Robot.from_toml("name = [", "<mine>")
    (tmp_path / "zero.toml").write_bytes(b"\0" * 64)
    with pytest.raises(wa.InputFileError):
        wa.Robot.from_file(tmp_path / "zero.toml")
    assert issubclass(wa.InputFileError, wa.WholearmError) and issubclass(wa.CannotDo, wa.WholearmError)


def test_families_load_by_instance_and_sweep_in_shards(scenarios, tmp_path):
    family = scenarios / "reach-horizontal-family.toml"
    base = wa.Scenario.load(family)
    count = base.family_count
    assert count and count >= 10
    k, drawn = wa.Scenario.load(family, instance=3).drawn
    assert k == 3 and drawn
    with pytest.raises(ValueError, match=f"has instances 0 to {count - 1}"):
        wa.Scenario.load(family, instance=count)
    all_instances = wa.Scenario.instances(family)
    assert len(all_instances) == count and all_instances[3].drawn == (3, drawn)
    out = tmp_path / "report"
    report = wa.sweep([scenarios / "reach-pillar.toml", scenarios / "reach-unreachable.toml"], out=out, shard=(1, 1))
    assert report.unexpected == 0 and len(report.runs) == 2 and report.shard == "1/1"
    assert json.loads((tmp_path / "report.json").read_text())["runs"] == report.to_dict()["runs"]
    assert (tmp_path / "report.md").read_text().startswith("#") or (tmp_path / "report.md").stat().st_size > 0
    half = wa.sweep([scenarios / "reach-pillar.toml", scenarios / "reach-unreachable.toml"], shard=(2, 2))
    assert [r["scenario"] for r in half.runs] == ["reach-unreachable"]
    with pytest.raises(ValueError, match="shard"):
        wa.sweep(scenarios / "reach-pillar.toml", shard=(3, 2))


def test_ctrl_c_cancels_a_run_and_finishes_its_log(scenarios, tmp_path):
    import signal
    import subprocess
    import sys
    import time

    log = tmp_path / "long.mcap"
    script = (
        "import sys, wholearm as wa\n"
        "print('start', flush=True)\n"
        f"wa.run({str(scenarios / 'reach-horizontal-moving.toml')!r}, log={str(log)!r})\n"
    )
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "start"
    # Signal once the run is under way: its log exists and has grown past the writer's first flush.
    deadline = time.monotonic() + 60
    while not (log.exists() and log.stat().st_size > 100_000) and time.monotonic() < deadline:
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode != 0 and "KeyboardInterrupt" in err, err
    read = wa.read_log(log)
    assert read.finished, read
    ticks = len(read.controller()["log_time"])
    whole = wa.Scenario.load(scenarios / "reach-horizontal-moving.toml")
    assert 0 < ticks < whole.duration * whole.rate, ticks
