# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Table 1 beside the paper's, the paper's values against its text, and its figures."""

import json
import math
from pathlib import Path
import re

import pytest
import yaml

from qrl_nav.cli import main
from qrl_nav.errors import ConfigError
from qrl_nav.learner.config import TrainConfig
from qrl_nav.results.figures import paper_figures, seed_band
from qrl_nav.results.table import paper_table, versus_paper

PAPER = Path(__file__).resolve().parents[2] / 'shared' / 'paper' / \
    'continuous-qrl-robot-navigation.md'
MAZES = ('3x3', '4x4', '5x5')


def parse_paper_table(text: str) -> dict[tuple[str, str], dict]:
    """Read Table 1 from the paper's text: tab-separated rows after its 'Model' header."""
    rows = {}
    for line in text.splitlines():
        cells = [re.sub(r'<[^>]+>|\$', '', cell).strip() for cell in line.split('\t')]
        name = re.fullmatch(r'([qhc])_\{(\d+),(\d+)\}', cells[0])
        if name is None or len(cells) != 11:
            continue
        model = '_'.join(name.groups())
        for index, maze in enumerate(MAZES):
            reward = [float(v) for v in cells[5 + index].split(r'\pm')]
            steps = [float(v) for v in cells[8 + index].split(r'\pm')] \
                if cells[8 + index] != 'nan' else [math.nan, math.nan]
            rows[(model, maze)] = {
                'weights': int(cells[1].replace(' ', '')), 'successes': int(cells[2 + index]),
                'reward_mean': reward[0], 'reward_std': reward[1],
                'steps_mean': steps[0], 'steps_std': steps[1]}
    return rows


def test_paper_table_data_is_the_papers_table_1():
    if not PAPER.is_file():
        pytest.skip(f'{PAPER} (the paper, in shared/ beside the repository) is not here')
    parsed = parse_paper_table(PAPER.read_text())
    data = paper_table()
    assert len(parsed) == 39 and set(data) == set(parsed)
    for cell, values in parsed.items():
        for key, value in values.items():
            ours = data[cell][key]
            if math.isnan(value):
                assert ours is None, (cell, key)
            else:
                assert ours == value, (cell, key, ours, value)


def test_verdict_is_on_the_success_rate():
    paper = {'successes': 10}
    assert versus_paper({'successes': 4, 'episodes': 10}, paper) == 'above'
    assert versus_paper({'successes': 10, 'episodes': 30}, paper) == 'level'
    assert versus_paper({'successes': 3, 'episodes': 10}, {'successes': 9}) == 'level'
    assert versus_paper({'successes': 9, 'episodes': 30}, paper) == 'below'


def write_run(root: Path, model: str, maze: str, seed: int, result: dict | None,
              returns: list[float] = ()) -> Path:
    run = root / f'{model}_{maze}_s{seed}'
    run.mkdir(parents=True)
    config = TrainConfig(model=model, maze=maze, seed=seed).to_dict()
    (run / 'config.yaml').write_text(yaml.safe_dump(config))
    if result is not None:
        (run / 'eval.json').write_text(json.dumps(result))
    lines = ['episode,global_step,return,steps,success,collision,qf1_loss,actor_loss,'
             'qf1_values,wall_s']
    lines += [f'{i + 1},{(i + 1) * 50},{r},50,0,0,,,,{i}' for i, r in enumerate(returns)]
    (run / 'episodes.csv').write_text('\n'.join(lines) + '\n')
    return run


ALL = {'successes': 10, 'episodes': 10, 'reward_mean': 12.5, 'reward_std': 0.1,
       'steps_mean': 20.0, 'steps_std': 1.0}
NONE = {'successes': 0, 'episodes': 10, 'reward_mean': -1.0, 'reward_std': 0.5,
        'steps_mean': None, 'steps_std': None}


def test_table_beside_the_paper_from_a_sweep_directory(tmp_path, capsys):
    sweep = tmp_path / 'sweep'
    for seed in (1, 2, 3):
        write_run(sweep, 'q_8_5', '5x5', seed, ALL)
        write_run(sweep, 'q_4_3', '3x3', seed, NONE if seed < 3 else ALL)
    write_run(sweep, 'c_7_7', '3x3', 1, None)  # unfinished: left out, and said so
    (sweep / 'configs').mkdir()  # a sweep's other files are no runs
    assert main(['table', str(sweep), '--paper', '--json']) == 0
    captured = capsys.readouterr()
    assert 'skipped 1 run(s) without eval.json' in captured.err
    assert "37 of the paper's 39 cells have no runs here" in captured.err
    rows = {(row['model'], row['maze']): row for row in json.loads(captured.out)}
    assert set(rows) == {('q_8_5', '5x5'), ('q_4_3', '3x3')}
    best = rows[('q_8_5', '5x5')]
    assert {k: best[k] for k in ('seeds', 'successes', 'episodes', 'steps_mean')} == \
        {'seeds': [1, 2, 3], 'successes': 30, 'episodes': 30, 'steps_mean': 20.0}
    assert best['paper'] == {'successes': 10, 'reward_mean': 4.97, 'reward_std': 7.61,
                             'steps_mean': 52.0, 'steps_std': 0.01}
    assert best['vs_paper'] == 'above'
    assert rows[('q_4_3', '3x3')]['paper']['steps_mean'] is None
    assert rows[('q_4_3', '3x3')]['vs_paper'] == 'above'  # 10/30 against 0/30
    assert main(['table', str(sweep), '--paper']) == 0
    markdown = capsys.readouterr().out.splitlines()
    assert markdown[0].startswith('| model | maze | seeds | SR [95 % CI] | paper SR | SR vs paper '
                                  '| reward [95 % CI] | paper reward | reward vs paper |')
    row = next(line for line in markdown if line.startswith('| q_8_5 |'))
    # Every run here scores 0/10 or 10/10: the runs' episodes correlate fully, so a cell of
    # three seeds holds three trials, and 30/30 against the paper's 10/30 is no verdict.
    assert row.startswith('| q_8_5 | 5x5 | 1-3 | 30/30 [0.46, 1.00] | 10/30 | consistent |')
    assert '| 12.50 [12.50, 12.50] | 4.97 +- 7.61 | consistent | 20.00 +- 1.00 | 52.00 ' \
           '+- 0.01 |' in row
    # Without --paper: today's table; a run named directly must be finished.
    assert main(['table', str(sweep / 'q_8_5_5x5_s1')]) == 0
    assert '| q_8_5 | 5x5 | 1 | 10/10 [' in capsys.readouterr().out
    assert main(['table', str(sweep / 'c_7_7_3x3_s1')]) == 2
    assert 'no eval.json' in capsys.readouterr().err


def test_table_warns_when_it_pools_runs_of_other_settings(tmp_path, capsys):
    write_run(tmp_path, 'c_7_7', '3x3', 1, ALL)
    other = write_run(tmp_path, 'c_7_7', '3x3', 2, ALL)
    config = yaml.safe_load((other / 'config.yaml').read_text())
    config['ddpg']['clip_actions'] = False
    (other / 'config.yaml').write_text(yaml.safe_dump(config))
    assert main(['table', str(tmp_path)]) == 0
    assert "c_7_7 3x3 pools runs that differ in ['ddpg']" in capsys.readouterr().err


def test_seed_band_averages_on_a_common_grid(tmp_path):
    low = write_run(tmp_path, 'c_7_7', '3x3', 1, None, [10.0] * 8)
    high = write_run(tmp_path, 'c_7_7', '3x3', 2, None, [12.0] * 4)
    grid, mean, std = seed_band([low, high], window=2)
    assert 100.0 <= grid[0] < 102.0  # the first mean of 2 episodes ends at step 100
    # the line ends where the shorter seed does (its episodes end at 50 ... 200)
    assert 198.0 < grid[-1] <= 200.0
    assert mean == pytest.approx(11.0) and std == pytest.approx(1.0)


def test_paper_figures_from_a_sweep(tmp_path, capsys):
    for model in ('q_4_3', 'h_4_3', 'c_7_7', 'q_8_5', 'c_256_256'):
        for seed in (1, 2):
            write_run(tmp_path / 'sweep', model, '3x3', seed, ALL,
                      [float(i % 7) + seed for i in range(60)])
    write_run(tmp_path / 'sweep', 'q_8_5', '3x3', 3, None, [1.0] * 30)  # still training
    assert main(['plot', str(tmp_path / 'sweep'), '--paper', '--out',
                 str(tmp_path / 'figures')]) == 0
    assert 'left out 1 unfinished run(s) (no eval.json): q_8_5_3x3_s3' in \
        capsys.readouterr().err
    for name in ('figure3.png', 'figure4.png', 'success_rates.png'):
        assert (tmp_path / 'figures' / name).stat().st_size > 10_000
    # the claims compare seeds with runs on all three mazes: none here, so no pairs to draw
    assert not (tmp_path / 'figures' / 'improvement.png').exists()
    with pytest.raises(ConfigError, match='no run of the figures'):
        paper_figures([write_run(tmp_path / 'other', 'c_5_5', '3x3', 1, None, [1.0])],
                      tmp_path / 'none', window=5)


def write_checkpoint_scores(run: Path, scores: list[int]) -> None:
    lines = ['global_step,successes,episodes,reward_mean,reward_std,steps_mean,steps_std']
    lines += [f'{(i + 1) * 10_000},{s},10,0.0,0.0,,' for i, s in enumerate(scores)]
    (run / 'checkpoint_evals.csv').write_text('\n'.join(lines) + '\n')


def test_steadiness_pools_the_late_checkpoints_of_every_seed(tmp_path, capsys):
    finals = {1: ALL, 2: NONE}
    late = {1: [0, 0, 10, 10, 10, 10, 10, 10, 10, 10, 10, 10],  # steady
            2: [0, 10, 10, 10, 10, 10, 10, 10, 9, 1, 2, 0]}  # swung at the end
    for seed in (1, 2):
        write_checkpoint_scores(write_run(tmp_path, 'q_8_5', '3x3', seed, finals[seed]),
                                late[seed])
    assert main(['table', str(tmp_path), '--steadiness', '--json']) == 0
    (row,) = json.loads(capsys.readouterr().out)
    # from 60k on: seed 1 has 7 at 10/10; seed 2 has 60k-80k at 10/10, then 9, 1, 2, 0
    assert row == {'model': 'q_8_5', 'maze': '3x3', 'seeds': [1, 2], 'late': 14,
                   'late_all': 10, 'late_few': 3, 'best_late': 10, 'finals': [10, 0],
                   'episodes': 10}
    assert main(['table', str(tmp_path), '--steadiness']) == 0
    assert '| q_8_5 | 3x3 | 10/14 | 3/14 | 10/10 | 10/10, 0/10 |' in capsys.readouterr().out
    # a run without checkpoint scores is left out of its cell, and the table says so
    (tmp_path / 'q_8_5_3x3_s2' / 'checkpoint_evals.csv').unlink()
    assert main(['table', str(tmp_path), '--steadiness']) == 0
    out, err = capsys.readouterr()
    assert '| q_8_5 | 3x3 | 7/7 | 0/7 | 10/10 | 10/10 |' in out
    assert 'skipped 1 run(s) without checkpoint_evals.csv' in err and 'q_8_5_3x3_s2' in err
    (tmp_path / 'q_8_5_3x3_s1' / 'checkpoint_evals.csv').unlink()
    assert main(['table', str(tmp_path), '--steadiness']) == 2
    assert 'no finished run with checkpoint_evals.csv' in capsys.readouterr().err
