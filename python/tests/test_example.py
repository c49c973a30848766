"""The shipped Python example runs from a clean checkout and says what it found."""

import subprocess
import sys


def test_the_workspace_example_runs(root, tmp_path):
    script = root / "examples" / "python_workspace.py"
    done = subprocess.run(
        [sys.executable, str(script), "--states", "20000", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert "20000 random states within the actuator limits" in done.stdout
    assert "reach-pillar: pass" in done.stdout
    assert (tmp_path / "run.mcap").stat().st_size > 0
