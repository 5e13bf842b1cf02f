# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""TensorBoard events of a run, read back by TensorBoard's own EventAccumulator."""

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from qrl_nav.learner.tensorboard import TensorBoardLog


def read_scalars(run_dir) -> dict[str, list[tuple[int, float]]]:
    """Every scalar series of a run directory as TensorBoard shows it (purges applied)."""
    events = EventAccumulator(str(run_dir), size_guidance={'scalars': 0})
    events.Reload()
    return {tag: [(event.step, event.value) for event in events.Scalars(tag)]
            for tag in events.Tags()['scalars']}


def test_cleanrl_tags_at_the_steps_cleanrl_logs_them(tmp_path):
    board = TensorBoardLog(tmp_path)
    for step in range(1, 251):
        losses = {'losses/qf1_loss': 0.5, 'losses/qf1_values': -1.0} if step > 150 else {}
        board.step(step, losses, wall_s=step / 50)
        if step % 40 == 0:
            board.episode(step, episodic_return=step / 10, length=40, success=step == 240)
    board.close()
    scalars = read_scalars(tmp_path)
    assert scalars['charts/episodic_return'] == [(s, s / 10) for s in (40, 80, 120, 160, 200,
                                                                      240)]
    assert scalars['charts/episodic_length'][0] == (40, 40.0)
    assert [v for _, v in scalars['charts/success']] == [0, 0, 0, 0, 0, 1]
    assert scalars['losses/qf1_loss'] == [(200, 0.5)]
    assert scalars['charts/SPS'] == [(100, 50.0), (200, 50.0)]
    assert 'losses/actor_loss' not in scalars


def test_a_resumed_run_supersedes_what_followed_its_checkpoint(tmp_path):
    first = TensorBoardLog(tmp_path)
    for step in (10, 20, 30):  # checkpoint after step 20; the episode at 30 is re-run
        first.episode(step, episodic_return=1.0, length=10, success=False)
        if step == 20:
            first.flush()
    first.close()  # what a killed process had flushed
    resumed = TensorBoardLog(tmp_path, start_step=20)
    for step in (30, 40):
        resumed.episode(step, episodic_return=2.0, length=10, success=True)
    resumed.close()
    assert read_scalars(tmp_path)['charts/episodic_return'] == [(10, 1.0), (20, 1.0),
                                                                (30, 2.0), (40, 2.0)]
    # A run started afresh in the directory hides every earlier attempt.
    fresh = TensorBoardLog(tmp_path)
    fresh.episode(5, episodic_return=3.0, length=5, success=False)
    fresh.close()
    assert read_scalars(tmp_path)['charts/episodic_return'] == [(5, 3.0)]
