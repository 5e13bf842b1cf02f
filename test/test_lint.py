# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The style check ROS reviewers run, as a test: ruff with ament's rules (pyproject.toml).

ament_flake8 and ament_pep257 are not what this package declares: ruff enforces their rules
(99 columns, single quotes, pep257 docstrings) in one tool that installs with the test
extra, and the Jazzy bundle's ament_flake8 and ament_pep257 cannot run here (no flake8 or
pydocstyle for its Python). ament_copyright's rule, a ``Copyright <year> <holder>`` line
before the licence's, is checked here too: the holder is The qrl_nav authors.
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


def test_every_source_file_names_its_copyright_holder_and_licence() -> None:
    """ament_copyright's rule: a ``Copyright <year> <holder>`` line, then the licence."""
    files = subprocess.run(['git', 'ls-files', '*.py', '*.c'], cwd=REPO, capture_output=True,
                           text=True, check=True).stdout.split()
    missing = []
    for name in files:
        head = (REPO / name).read_text().splitlines()[:3]
        copyright_lines = [line for line in head if 'Copyright' in line]
        if not (copyright_lines and 'Copyright 2026 The qrl_nav authors' in copyright_lines[0]
                and any('SPDX-License-Identifier: Apache-2.0' in line for line in head)):
            missing.append(name)
    assert files and not missing, missing


def test_the_c_sources_compile_with_their_headers(tmp_path) -> None:
    """A header line must be a comment in the file's own language (C: not '#')."""
    import shutil
    compiler = shutil.which('cc') or shutil.which('gcc')
    if compiler is None:
        import pytest
        pytest.skip('no C compiler')
    for name in ('qrl_nav/models/adam_kernel.c', 'qrl_nav/models/circuit_kernel.c'):
        result = subprocess.run([compiler, '-fsyntax-only', '-std=c11', str(REPO / name)],
                                capture_output=True, text=True, timeout=120)
        assert result.returncode == 0, result.stderr[-2000:]
