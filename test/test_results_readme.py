# SPDX-License-Identifier: Apache-2.0
"""The README's results block is what scripts/results_readme.py makes of the committed runs."""

from pathlib import Path
import re
import subprocess
import sys

REPO = Path(__file__).resolve().parents[1]


def test_readme_results_block_matches_the_committed_runs():
    result = subprocess.run([sys.executable, 'scripts/results_readme.py', 'docs/results/table1',
                             'docs/results/claims'], cwd=REPO, capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    readme = (REPO / 'README.md').read_text()
    block = re.search(r'<!-- results -->\n(.*?)<!-- /results -->', readme, flags=re.S)
    assert block, 'README.md has no <!-- results --> block'
    assert block.group(1) == result.stdout, (
        'README.md results block differs from the committed runs: run `python '
        'scripts/results_readme.py docs/results/table1 docs/results/claims --write README.md`')
