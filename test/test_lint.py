# SPDX-License-Identifier: Apache-2.0
"""
The style check ROS reviewers run, as a test: ruff with ament's rules (pyproject.toml).

ament_flake8 and ament_pep257 are not what this package declares: ruff enforces their rules
(99 columns, single quotes, pep257 docstrings) in one tool that installs with the test
extra, and the Jazzy bundle's ament_flake8 and ament_pep257 cannot run here (no flake8 or
pydocstyle for its Python). ament_copyright wants a ``Copyright <year> <holder>`` line,
which the files' ``SPDX-License-Identifier`` lines do not carry.
"""

from pathlib import Path
import subprocess
import sys

REPO = Path(__file__).resolve().parent.parent


def test_ruff_finds_nothing() -> None:
    ruff = Path(sys.executable).parent / 'ruff'
    result = subprocess.run([str(ruff), 'check', '--no-cache', str(REPO)], cwd=REPO,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
