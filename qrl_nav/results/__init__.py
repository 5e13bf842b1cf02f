# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Results of training runs: the paper's Table 1 beside ours, and its training-curve figures.

- :mod:`qrl_nav.results.runs`: finding run directories (a run, a sweep, a results tree)
  and reading their episode logs.
- :mod:`qrl_nav.results.table`: ``qrl-nav table``, seeds pooled per (model, maze) as
  Table 1 pools them, optionally beside the paper's values (``paper_table1.csv``,
  transcribed from the paper's Table 1 and tested against its text).
- :mod:`qrl_nav.results.figures`: ``qrl-nav plot``, the curves of given runs, or the
  paper's Figures 3 and 4 from a sweep.
"""
