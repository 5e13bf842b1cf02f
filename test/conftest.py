# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Fixtures shared by the tests that run nodes as processes (``node_processes.py``)."""

from node_processes import Processes, node_env
import pytest


@pytest.fixture
def procs(tmp_path, request):
    """Children of one test over DDS on loopback, all killed when it ends."""
    logs = tmp_path / 'logs'
    logs.mkdir()
    processes = Processes(node_env(request.node.name), logs)
    yield processes
    processes.kill_all()
