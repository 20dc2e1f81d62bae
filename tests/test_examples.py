"""Every script in examples/ runs as a user would run it, in a fresh folder, and
leaves what it says it leaves."""
from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from waiting import HANG_S

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))


def _run(script: Path, tmp_path: Path, out_dir: Path | None = None) -> str:
    """Run ``script OUT_DIR`` in ``tmp_path`` (OUT_DIR: tmp_path unless given)."""
    env = {**os.environ, "MPLBACKEND": "Agg", "VCRW_PROGRESS": "0"}
    target = tmp_path if out_dir is None else out_dir
    out = subprocess.run([sys.executable, str(script), str(target)], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=HANG_S)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_there_are_three_examples():
    assert [p.name for p in EXAMPLES] == ["mujoco_loop.py", "parameter_study.py",
                                          "read_log.py"]


def test_parameter_study(tmp_path):
    """Into a folder that does not exist yet: the script makes it."""
    out = _run(ROOT / "examples" / "parameter_study.py", tmp_path, tmp_path / "new" / "dir")
    png = tmp_path / "new" / "dir" / "stiffness_study.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "k =   200 N/m: T = 0.4973 s" in out        # Table I's cycle (docs/model.md)


def test_read_log(tmp_path):
    out = _run(ROOT / "examples" / "read_log.py", tmp_path, tmp_path / "new")
    assert (tmp_path / "new" / "vcrw1_walk.mcap").is_file()
    with open(tmp_path / "new" / "vcrw1_theta1.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t [s]", "theta1 [rad]", "theta1' [rad/s]"]
    t = [float(r[0]) for r in rows[1:]]
    assert t[0] == 0.0 and abs(t[-1] - 10.0) < 1e-9 and len(t) > 4000
    assert "reference engine" in out


def test_mujoco_loop(tmp_path):
    out = _run(ROOT / "examples" / "mujoco_loop.py", tmp_path)
    line = next(s for s in out.splitlines() if s.startswith("step period"))
    T = float(line.split(":")[1].split()[0])
    assert T == pytest.approx(0.4973, rel=0.01)        # the exact Table I cycle (1 %)
