# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""The results blocks of docs/results.md and the README are what the committed runs give."""

from pathlib import Path
import subprocess
import sys

REPO = Path(__file__).resolve().parents[1]
SWEEPS = ['docs/results/table1', 'docs/results/claims']
SCRIPT = [sys.executable, 'scripts/results_readme.py', *SWEEPS]


def test_results_blocks_match_the_committed_runs():
    """Both pages' blocks in one pass: reading and testing the runs takes most of it."""
    for page, marker in (('docs/results.md', 'results'), ('README.md', 'headline')):
        text = (REPO / page).read_text()
        assert f'<!-- {marker} -->' in text and f'<!-- /{marker} -->' in text, page
    result = subprocess.run([*SCRIPT, '--check', 'docs/results.md', 'README.md'], cwd=REPO,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]


def test_a_stale_block_is_named(tmp_path):
    page = tmp_path / 'page.md'
    page.write_text('# Results\n\n<!-- headline -->\n- nothing yet\n<!-- /headline -->\n')
    before = page.read_text()
    result = subprocess.run([sys.executable, 'scripts/results_readme.py', str(tmp_path),
                             '--check', str(page)], cwd=REPO, capture_output=True, text=True,
                            timeout=600)  # a sweep without runs: quick
    assert result.returncode == 1 and f'{page}: the results blocks differ' in result.stderr
    assert page.read_text() == before  # --check writes nothing
