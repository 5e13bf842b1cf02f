# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
``qrl-nav sweep``: the paper's whole grid (models x mazes x seeds) as one resumable command.

- :mod:`.spec`: the sweep file (YAML) and its validation.
- :mod:`.state`: what the sweep directory says on disk (run phases, locks, sweep.json,
  the ETA); no torch, no Ray.
- :mod:`.task`: one Ray task, a run or stacked seeds as a ``qrl-nav train`` child process.
- :mod:`.report`: the progress line, durations, the overhead summary.
- :mod:`.driver`: the command, Ray start, submission and ``--status``.

A sweep directory ``DIR`` holds one ordinary run directory per cell,
``DIR/<model>_<maze>_s<seed>``, exactly what ``qrl-nav train`` writes, plus each run's
``train.log`` (the trainer's output), ``DIR/configs/`` (each cell's TrainConfig),
``DIR/sweep.json`` and the locks. ``qrl-nav table DIR --paper`` and
``qrl-nav plot DIR --paper --out FIGURES`` read it like any runs.
"""
