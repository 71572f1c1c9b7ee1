"""The test policy of ``conftest.py``: under ``CI`` a skip fails the run, whether a test skips
itself or a whole module skips at collection (``tests/test_warp.py``'s ``importorskip``); without
``CI`` both stay skips."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

MODULE_SKIP = 'import pytest\npytest.importorskip("tactile_no_such_module")\n\n\ndef test_never_collected():\n    pass\n'
TEST_SKIP = 'import pytest\n\n\ndef test_skips():\n    pytest.skip("no GL")\n\n\ndef test_runs():\n    pass\n'


def _pytest(folder: Path, ci: bool) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    if ci:
        env["CI"] = "1"
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(folder)], capture_output=True, text=True, env=env, cwd=folder, timeout=120)


@pytest.mark.parametrize("body", [MODULE_SKIP, TEST_SKIP], ids=["module_at_collection", "test"])
def test_a_skip_fails_under_ci_and_stays_a_skip_without(tmp_path: Path, body: str) -> None:
    shutil.copy(Path(__file__).with_name("conftest.py"), tmp_path / "conftest.py")
    (tmp_path / "test_probe.py").write_text(body)
    (tmp_path / "test_other.py").write_text("def test_other():\n    pass\n")
    local = _pytest(tmp_path, ci=False)
    assert local.returncode == 0 and "1 skipped" in local.stdout, local.stdout
    ci = _pytest(tmp_path, ci=True)
    assert ci.returncode != 0 and "in CI, where it must run" in ci.stdout, ci.stdout
