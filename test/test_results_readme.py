# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""The results blocks of docs/results.md and the README are what the committed runs give."""

import importlib.util
import json
from pathlib import Path
import subprocess
import sys

REPO = Path(__file__).resolve().parents[1]
SWEEPS = [sweep for sweep in ('docs/results/table1', 'docs/results/claims',
                              'docs/results/followon')
          if (REPO / sweep).is_dir()]  # as scripts/land_runs.sh reads them
SCRIPT = [sys.executable, 'scripts/results_readme.py', *SWEEPS]


def test_results_blocks_match_the_committed_runs():
    """Both pages' blocks in one pass: reading and testing the runs takes most of it."""
    for page, marker in (('docs/results.md', 'results'), ('README.md', 'headline')):
        text = (REPO / page).read_text()
        assert f'<!-- {marker} -->' in text and f'<!-- /{marker} -->' in text, page
    result = subprocess.run([*SCRIPT, '--committed', '--check', 'docs/results.md', 'README.md'],
                            cwd=REPO, capture_output=True, text=True, timeout=600)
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


def load_script():
    spec = importlib.util.spec_from_file_location('results_readme',
                                                  REPO / 'scripts' / 'results_readme.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def write_summaries(root: Path, summaries: list[dict]) -> list[Path]:
    runs = []
    for summary in summaries:
        run = root / f"{summary['model']}_{summary['maze']}_s{summary['seed']}"
        run.mkdir(parents=True)
        (run / 'summary.json').write_text(json.dumps(summary))
        runs.append(run)
    return runs


def test_what_the_seeds_cost_counts_a_stack_once(tmp_path):
    """Shares add up; a stack without them counts once; seeds resumed alone are named."""
    base = {'model': 'q_8_5', 'maze': '3x3'}
    # a stack cut at 450 CPU-s, then each seed alone for 250 more
    shared = [{**base, 'seed': seed, 'cpu_s': 700.0, 'cpu_share_s': 400.0}
              for seed in (1, 2, 3)]
    old_stack = [{**base, 'maze': '4x4', 'seed': seed, 'cpu_s': 600.0,
                  'stacked_seeds': [1, 2, 3]} for seed in (1, 2, 3)]
    alone = [{**base, 'maze': '5x5', 'seed': 1, 'cpu_s': 500.0}]
    family_costs = load_script().family_costs
    lines = family_costs(write_summaries(tmp_path, shared + old_stack + alone), stack=3)
    assert lines[2] == '| quantum (q_*) | 7 | 329 | 0.6 |'  # (3 x 400 + 600 + 500) / 7
    assert lines[-1].startswith('\n1 of these runs were resumed seed by seed')
    assert len(family_costs(write_summaries(tmp_path / 'alone', alone), stack=1)) == 3


def test_committed_reads_only_the_runs_git_tracks(tmp_path):
    """A sweep's finished runs that are not landed yet stay out of the committed blocks."""
    from qrl_nav.results.runs import RUN_MARKER
    sweep = tmp_path / 'claims'
    for name in ('c_16_16_3x3_s1', 'c_16_16_3x3_s2'):
        (sweep / name).mkdir(parents=True)
        for file in (RUN_MARKER, 'eval.json'):
            (sweep / name / file).write_text('{}\n')
    git = ['git', '-c', 'user.name=t', '-c', 'user.email=t@t', '-C', str(tmp_path)]
    subprocess.run([*git, 'init', '-q'], check=True)
    subprocess.run([*git, 'add', 'claims/c_16_16_3x3_s1'], check=True)
    subprocess.run([*git, 'commit', '-q', '-m', 'one run'], check=True)
    script = load_script()
    assert [run.name for run in script.finished(sweep)] == ['c_16_16_3x3_s1', 'c_16_16_3x3_s2']
    assert [run.name for run in script.finished(sweep, committed=True)] == ['c_16_16_3x3_s1']


def test_a_sweep_short_of_its_plan_marks_the_verdicts_interim(tmp_path):
    """Fewer finished runs than the spec plans: the blocks say so; a whole sweep: nothing."""
    planned = {f'{model}_3x3_s{seed}': {'state': 'pending'}
               for model in ('q_8_5', 'c_16_16') for seed in (4, 5, 6)}
    sweep = tmp_path / 'claims'
    sweep.mkdir()
    (sweep / 'sweep.json').write_text(json.dumps({'runs': planned}))
    interim = load_script().interim
    runs = [sweep / name for name in planned]
    assert interim(runs[:5]).startswith(
        f'**Interim**: These verdicts read 5 of the 6 runs `{sweep}` plans:')
    assert interim(runs) == ''
    assert interim([tmp_path / 'other' / 'run']) == ''  # no sweep.json: no plan to fall short of


def test_the_table_heading_says_what_a_run_of_episodes_counts_as():
    """D = 1 + (m - 1) rho: m episodes count as m / D trials; rho = 0 leaves them all."""
    heading = load_script().table_heading
    rows = [{'icc': 0.5, 'design_effect': 5.5, 'episodes': 20, 'seeds': [1, 2]},
            {'icc': 0.5, 'design_effect': 5.5, 'episodes': 30, 'seeds': [1, 2, 3]}]
    assert "correlation of test outcomes is 0.50, so a run's 10 test episodes count as 1.8 " \
        'independent trials, design effect 5.50;' in heading(rows)
    rows = [{'icc': 0.0, 'design_effect': 1.0, 'episodes': 30, 'seeds': [1, 2, 3]}]
    assert "a run's 10 test episodes count as 10.0 independent trials" in heading(rows)
