"""A fresh clone: `make validate` works and leaves every tracked file as it was.

The shipped run's videos are not in the repository; the first `make validate`
renders them (`waterentry synth --videos-only`), and nothing else may be
written into data/raw/: its log and truth are inputs kept in git. This runs
the README's command as a user meets it, virtual environment included.
"""

from __future__ import annotations

import json
import hashlib
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUN = Path("data/raw/paper-30deg-0.7MPa")


def _git(*args, cwd):
    return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, check=True)


@pytest.mark.slow
def test_make_validate_on_a_fresh_clone_leaves_git_status_clean(tmp_path):
    if shutil.which("git") is None or shutil.which("make") is None:
        pytest.skip("needs git and make")
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    clone = tmp_path / "clone"
    _git("clone", "-q", str(ROOT), str(clone), cwd=tmp_path)
    assert not (clone / RUN / "underwater.mp4").exists()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("VIRTUAL_ENV", "PYTHONPATH"))}
    r = subprocess.run(["make", "validate"], cwd=clone, env=env, capture_output=True, text=True,
                       timeout=900)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "verdict:" in r.stdout
    status = _git("status", "--porcelain", "--untracked-files=no", cwd=clone).stdout
    assert status == "", f"make validate rewrote tracked files:\n{status}"
    # the rendered videos are the ones the committed truth was written with
    recorded = json.loads((clone / RUN / "truth/provenance.json").read_text())["sha256"]
    for name in ("onshore.mp4", "underwater.mp4"):
        digest = hashlib.sha256((clone / RUN / name).read_bytes()).hexdigest()
        assert digest == recorded[name], name
    # and a second run has nothing to render or recompute
    mtimes = {n: (clone / RUN / n).stat().st_mtime_ns for n in ("onshore.mp4", "underwater.mp4")}
    r2 = subprocess.run(["make", "validate"], cwd=clone, env=env, capture_output=True, text=True,
                        timeout=300)
    assert r2.returncode == 0
    assert "stages run: none;" in r2.stdout, r2.stdout[-2000:]
    assert {n: (clone / RUN / n).stat().st_mtime_ns for n in mtimes} == mtimes
    assert _git("status", "--porcelain", "--untracked-files=no", cwd=clone).stdout == ""
