"""Every test runs in a temporary folder of its own (the current directory is moved
there, for module- and session-wide fixtures too), so a relative output path can never
land in the repository; and the session checks that the checkout gained no output
files."""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


#: What the commands write (tables, logs, videos, figures): such a file appearing in
#: the checkout during the session is a test that wrote outside its folder.
OUTPUT_SUFFIXES = (".csv", ".parquet", ".mcap", ".mp4", ".png", ".pdf", ".json", ".txt")


def _untracked() -> set[str] | None:
    """Untracked, not ignored output files of the checkout (None when git cannot
    tell)."""
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain",
                              "--untracked-files=all"], capture_output=True, text=True,
                             timeout=120)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if out.returncode != 0:
        return None
    return {line[3:] for line in out.stdout.splitlines()
            if line.startswith("??") and line.endswith(OUTPUT_SUFFIXES)}


@pytest.fixture(scope="session", autouse=True)
def _session_folder(tmp_path_factory):
    before = _untracked()
    old = os.getcwd()
    os.chdir(tmp_path_factory.mktemp("cwd"))
    yield
    os.chdir(old)
    after = _untracked()
    if before is not None and after is not None:
        assert after <= before, f"tests wrote into the checkout: {sorted(after - before)}"


@pytest.fixture(autouse=True)
def _test_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
