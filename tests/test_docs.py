"""The example script and the README's Python snippet run as written."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    env["MPLBACKEND"] = "Agg"
    return env


def test_own_robot_example_runs_and_converges():
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "own_robot.py")], capture_output=True, text=True, env=_env(), timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "status success" in out.stdout


def test_readme_python_snippet_runs():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "README has no python block"
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", "\n".join(blocks)], capture_output=True, text=True, env=_env(), timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert float(out.stdout.strip().splitlines()[0]) < 0.01  # the printed final position error, m


def test_readme_holds_exactly_two_setup_commands_and_ci_uses_one():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert text.count("<!-- main-command -->") == 1 and text.count("<!-- test-command -->") == 1
    assert "test-command" in (ROOT / ".ci" / "run").read_text()
