# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""The tail-averaged actor: its mean, its window, and that it never changes training."""

import csv
import json
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest
import torch
from torch import nn

from qrl_nav.cli import main
from qrl_nav.learner.checkpoint import load_policy
from qrl_nav.learner.tail import SNAPSHOT_EVERY, TailAverage
from qrl_nav.learner.trainer import Trainer

TAIL_RUN = ['--model', 'c_7_7', '--maze', '3x3', '--steps', '2000', '--tail-average-steps',
            '1500', '--learning-starts', '100', '--checkpoint-every', '200', '--quiet']
"""A tiny run whose last 1,500 steps hold two snapshots, at steps 1,000 and 2,000 (the end)."""


def rows(run: Path) -> list[dict]:
    """Every column of episodes.csv but the wall time."""
    with open(run / 'episodes.csv', newline='') as handle:
        return [{k: v for k, v in row.items() if k != 'wall_s'} for row in csv.DictReader(handle)]


def parameters(actor: nn.Module) -> dict[str, torch.Tensor]:
    return {name: value.detach().clone() for name, value in actor.named_parameters()}


def test_window_takes_the_multiples_of_the_snapshot_period_in_the_tail() -> None:
    tail = TailAverage(window_steps=3 * SNAPSHOT_EVERY, end_step=10 * SNAPSHOT_EVERY)
    taken = [step for step in range(1, 10 * SNAPSHOT_EVERY + 1) if tail.due(step)]
    assert taken == [8 * SNAPSHOT_EVERY, 9 * SNAPSHOT_EVERY, 10 * SNAPSHOT_EVERY]
    assert not any(TailAverage(0, 10_000).due(step) for step in range(1, 10_001))


def test_mean_is_the_elementwise_mean_of_the_snapshots_and_keeps_buffers() -> None:
    actor = nn.Linear(3, 2)
    actor.register_buffer('action_scale', torch.tensor([5.0, 5.0]))
    tail = TailAverage(window_steps=3000, end_step=3000)
    snapshots = []
    generator = torch.Generator().manual_seed(0)
    for step in (1000, 2000, 3000):
        with torch.no_grad():
            for parameter in actor.parameters():
                parameter.copy_(torch.randn(parameter.shape, generator=generator))
        snapshots.append(parameters(actor))
        tail.add(actor, step)
    actor.action_scale.fill_(7.0)  # buffers come from the final actor as it is
    averaged = tail.actor(actor)
    for name, value in averaged.named_parameters():
        want = torch.stack([s[name].double() for s in snapshots]).mean(0).float()
        torch.testing.assert_close(value, want, rtol=0, atol=1e-7)
        assert not torch.equal(value, snapshots[-1][name])
    assert torch.equal(averaged.action_scale, torch.tensor([7.0, 7.0]))
    assert tail.metadata() == {'window_steps': 3000, 'snapshot_every': SNAPSHOT_EVERY,
                               'snapshots': 3, 'first_step': 1000, 'last_step': 3000}
    with pytest.raises(ValueError, match='no snapshot'):
        TailAverage(1000, 5000).actor(actor)


def test_a_checkpoint_of_another_window_starts_the_mean_afresh() -> None:
    actor = nn.Linear(2, 1)
    tail = TailAverage(2000, 4000)
    tail.add(actor, 3000)
    same = TailAverage(2000, 4000)
    same.load_state_dict(tail.state_dict())
    assert same.count == 1 and same.first_step == 3000
    extended = TailAverage(2000, 6000)  # a run extended to 6,000 steps
    extended.load_state_dict(tail.state_dict())
    assert extended.count == 0 and extended.first_step is None
    TailAverage(2000, 4000).load_state_dict(None)  # a checkpoint from before the average


@pytest.fixture(scope='module')
def tail_run(tmp_path_factory) -> tuple[Path, dict[int, dict[str, torch.Tensor]]]:
    """
    One tiny run with the average (seed 5), the reference of the tests below.

    :return: its directory, and the actor's weights at each 1,000th step, copied as it ran
    """
    seen, original = {}, Trainer.step_done

    def spy(self) -> None:
        if self.global_step % SNAPSHOT_EVERY == 0:
            seen[self.global_step] = parameters(self.learner.actor)
        original(self)

    run = tmp_path_factory.mktemp('tail') / 'run'
    Trainer.step_done = spy
    try:
        assert main(['train', *TAIL_RUN, '--seed', '5', '--out', str(run)]) == 0
    finally:
        Trainer.step_done = original
    return run, seen


def test_training_is_the_same_with_and_without_the_average(tail_run, tmp_path) -> None:
    """Bit for bit: the episode log and the final actor; only the tail run has its policy."""
    with_tail, _ = tail_run
    without = tmp_path / 'without'
    assert main(['train', *TAIL_RUN, '--seed', '5', '--tail-average-steps', '0', '--no-eval',
                 '--out', str(without)]) == 0
    assert rows(with_tail) == rows(without)
    final_with, _ = load_policy(str(with_tail))
    final_without, _ = load_policy(str(without))
    for name, value in parameters(final_without).items():
        assert torch.equal(parameters(final_with)[name], value), name
    assert not (without / 'policy_tail.pt').exists()
    tail_actor, metadata = load_policy(str(with_tail / 'policy_tail.pt'))
    assert metadata['tail_average']['snapshots'] == 2
    assert metadata['steps'] == 2000 and metadata['seed'] == 5
    assert any(not torch.equal(value, parameters(final_with)[name])
               for name, value in parameters(tail_actor).items())
    evaluated = json.loads((with_tail / 'eval_tail.json').read_text())
    assert evaluated['episodes'] == 10 and set(evaluated) == set(
        json.loads((with_tail / 'eval.json').read_text()))


def test_the_mean_is_of_the_actors_at_the_snapshot_steps(tail_run) -> None:
    """The averaged actor equals the mean of the actor's weights copied at each 1,000th step."""
    run, seen = tail_run
    assert sorted(seen) == [1000, 2000]
    averaged, metadata = load_policy(str(run / 'policy_tail.pt'))
    assert metadata['tail_average']['first_step'] == 1000
    for name, value in averaged.named_parameters():
        want = torch.stack([seen[step][name].double() for step in (1000, 2000)]).mean(0)
        torch.testing.assert_close(value, want.float(), rtol=0, atol=1e-7)


def test_a_run_killed_in_its_tail_resumes_to_the_same_average(tail_run, tmp_path) -> None:
    whole, _ = tail_run
    killed = tmp_path / 'killed'
    victim = subprocess.Popen([sys.executable, '-m', 'qrl_nav.cli', 'train', *TAIL_RUN,
                               '--seed', '5', '--no-eval', '--out', str(killed)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline, step = time.monotonic() + 240, 0
    while step <= SNAPSHOT_EVERY and victim.poll() is None and time.monotonic() < deadline:
        time.sleep(0.1)
        try:
            step = torch.load(killed / 'checkpoint.pt', weights_only=True)['global_step']
        except (OSError, RuntimeError, EOFError):
            continue
    victim.send_signal(signal.SIGKILL)
    victim.wait()
    checkpoint = torch.load(killed / 'checkpoint.pt', weights_only=True)
    assert SNAPSHOT_EVERY < checkpoint['global_step'] < 2000, 'the kill missed the tail'
    assert checkpoint['tail']['count'] == 1
    assert main(['train', '--resume', str(killed), '--no-eval', '--quiet']) == 0
    assert rows(whole) == rows(killed)
    want, _ = load_policy(str(whole / 'policy_tail.pt'))
    got, metadata = load_policy(str(killed / 'policy_tail.pt'))
    assert metadata['tail_average']['snapshots'] == 2
    for name, value in parameters(want).items():
        assert torch.equal(parameters(got)[name], value), name


def test_stacked_seeds_average_as_their_single_runs(tail_run, tmp_path) -> None:
    """The claims sweep stacks seeds: each stacked seed's average is its single run's."""
    single, _ = tail_run
    assert main(['train', *TAIL_RUN, '--seeds', '4', '5', '--no-eval',
                 '--out', str(tmp_path / 'stacked')]) == 0
    assert rows(tmp_path / 'stacked_s5') == rows(single)
    want, _ = load_policy(str(single / 'policy_tail.pt'))
    got, metadata = load_policy(str(tmp_path / 'stacked_s5' / 'policy_tail.pt'))
    assert metadata['seed'] == 5 and metadata['tail_average']['snapshots'] == 2
    for name, value in parameters(want).items():
        assert torch.equal(parameters(got)[name], value), name
