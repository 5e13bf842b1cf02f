# SPDX-License-Identifier: Apache-2.0
"""
The README's Table 1 block from a sweep directory.

Progress, the table beside the paper's, how steady each cell's actors were over its
checkpoints, and the measured time per family.

Usage: ``python scripts/table1_readme.py docs/results/table1`` (prints Markdown). Only
finished runs (``eval.json``) count; a stacked task's CPU time is its process's, shared by
its seeds, so it is counted once per task.
"""

import argparse
import json
from pathlib import Path
import statistics

from qrl_nav.results.runs import find_runs
from qrl_nav.results.table import (
    LATE_STEP,
    beside_paper,
    markdown,
    paper_table,
    split_scored,
    steadiness_markdown,
    steadiness_rows,
    table_rows,
)

FAMILIES = {'q': 'quantum (q_*)', 'h': 'hybrid (h_*)', 'c': 'classical (c_*)'}


def family_times(run_dirs: list[Path]) -> list[str]:
    """Per family: runs, wall time per task and CPU time per run (a task's CPU / its seeds)."""
    tasks: dict[str, dict[tuple, dict]] = {}
    for run in run_dirs:
        summary = json.loads((run / 'summary.json').read_text())
        seeds = tuple(summary.get('stacked_seeds') or [summary['seed']])
        key = (summary['model'], summary['maze'], seeds)
        tasks.setdefault(summary['model'][0], {})[key] = summary
    lines = ['| family | runs | tasks | wall per task (s) | CPU per run (s) |',
             '|---|---:|---:|---:|---:|']
    for letter, name in FAMILIES.items():
        found = tasks.get(letter, {})
        if not found:
            continue
        runs = sum(len(key[2]) for key in found)
        wall = statistics.mean(s['wall_s'] for s in found.values())
        cpu = sum(s['cpu_s'] for s in found.values()) / runs
        lines.append(f'| {name} | {runs} | {len(found)} | {wall:,.0f} | {cpu:,.0f} |')
    return lines


def overhead(sweep: Path) -> str:
    """Ray start and process start-up over the sweep's sessions, from sweep.json."""
    state = json.loads((sweep / 'sweep.json').read_text())
    starts = [s['ray_start_s'] for s in state['sessions'] if 'ray_start_s' in s]
    setups = [p['process_s'] - p['train_s'] - p.get('eval_s', 0.0)
              for s in state['sessions'] for t in s['tasks'] for p in t.get('processes', [])
              if p.get('train_s') is not None]  # None: not reported (resumed runs)
    text = f'{len(state["sessions"])} session(s); Ray start {min(starts):.1f}-{max(starts):.1f} s'
    if setups:
        text += (f'; per task, process start-up and set-up {statistics.mean(setups):.1f} s '
                 f'mean ({max(setups):.1f} s max)')
    return text + f'; code {state.get("code")}'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    parser.add_argument('sweep', type=Path)
    args = parser.parse_args()
    run_dirs, unfinished = find_runs([str(args.sweep)], require='eval.json')
    paper = paper_table()
    rows = beside_paper(table_rows(run_dirs), paper)
    complete = sum(len(row['seeds']) == 3 for row in rows)
    print(f'{len(run_dirs)} of {len(paper) * 3} runs finished ({complete} of {len(paper)} '
          f'cells with all three seeds; {len(unfinished)} started and not finished).\n')
    print(markdown(rows))
    print()
    print(f'Steadiness: the checkpoint actors from {LATE_STEP:,} steps on (every 10,000 '
          'steps, 10 test episodes each, the same test as the final actor), pooled over '
          'seeds.\n')
    scored, unscored = split_scored(run_dirs)
    print(steadiness_markdown(steadiness_rows(scored)))
    if unscored:
        print(f'\nWithout checkpoint scores (their kept actors did not survive the session '
              f'that trained them): {", ".join(sorted(run.name for run in unscored))}.')
    print()
    print('\n'.join(family_times(run_dirs)))
    print()
    print(f'Sweep overhead: {overhead(args.sweep)}.')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
