# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""The results blocks of docs/results.md and the README are what the committed runs give."""

from pathlib import Path
import re
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[1]
SWEEPS = ['docs/results/table1', 'docs/results/claims']


@pytest.mark.parametrize('page, marker, flags', [
    ('docs/results.md', 'results', []), ('README.md', 'headline', ['--headline'])])
def test_results_blocks_match_the_committed_runs(page, marker, flags):
    result = subprocess.run([sys.executable, 'scripts/results_readme.py', *SWEEPS, *flags],
                            cwd=REPO, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    text = (REPO / page).read_text()
    block = re.search(f'<!-- {marker} -->\n(.*?)<!-- /{marker} -->', text, flags=re.S)
    assert block, f'{page} has no <!-- {marker} --> block'
    assert block.group(1) == result.stdout, (
        f'{page}: the {marker} block differs from the committed runs: run `python '
        f'scripts/results_readme.py {" ".join(SWEEPS)} --write README.md docs/results.md`')
