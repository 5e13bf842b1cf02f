# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The documentation site, its generated reference pages and every relative link.

The site builds with warnings as errors; the reference pages are the code's; every
relative link and anchor in the README and the docs resolves.
"""

import os
from pathlib import Path
import re
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / name for name in ('README.md', 'SECURITY.md', 'CONTRIBUTING.md',
                                  'CHANGELOG.md')] + sorted((REPO / 'docs').rglob('*.md'))
LINK = re.compile(r'(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)')


def test_the_site_builds_with_warnings_as_errors(tmp_path):
    result = subprocess.run([sys.executable, '-m', 'mkdocs', 'build', '--strict', '--site-dir',
                             str(tmp_path / 'site')], cwd=REPO, capture_output=True, text=True,
                            env={**os.environ, 'NO_MKDOCS_2_WARNING': '1'}, timeout=300)
    assert result.returncode == 0, result.stderr[-4000:]
    assert (tmp_path / 'site' / 'reference' / 'cli' / 'index.html').is_file()


def test_the_reference_pages_are_generated_from_the_code():
    result = subprocess.run([sys.executable, 'scripts/reference_docs.py', '--check'], cwd=REPO,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]


def anchors(page: Path) -> set[str]:
    """GitHub's and mkdocs' heading anchors: lower case, punctuation dropped, '-' for ' '."""
    found = set()
    for line in page.read_text().splitlines():
        if line.startswith('#'):
            title = line.lstrip('#').strip().lower()
            found.add(re.sub(r'[^\w\- ]', '', title).replace(' ', '-'))
    return found


@pytest.mark.parametrize('page', PAGES, ids=[str(p.relative_to(REPO)) for p in PAGES])
def test_every_relative_link_resolves(page):
    broken = []
    for match in LINK.finditer(page.read_text()):
        target = match.group(1) or match.group(2)
        if re.match(r'[a-z]+:', target):
            continue
        path, _, anchor = target.partition('#')
        resolved = (page.parent / path) if path else page
        if not resolved.exists():
            broken.append(target)
        elif anchor and resolved.suffix == '.md' and anchor not in anchors(resolved):
            broken.append(target)
    assert not broken, f'{page.relative_to(REPO)}: {broken}'
