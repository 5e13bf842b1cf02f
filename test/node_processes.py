# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Test helper: nodes as real processes over Cyclone DDS on loopback, one test's worth.

Every process is a ``subprocess`` child with the test's own ROS_DOMAIN_ID and Discovery
Tag and the shipped loopback config (:func:`node_env`); no participant exists in the
pytest process. Every wait has a deadline, and the ``procs`` fixture (``conftest.py``)
kills whatever is left when a test ends.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import textwrap
import time

import pytest

REPO = Path(__file__).resolve().parent.parent


class Processes:
    """Children of one test, with their output in files; all killed at the end."""

    log_suffix = '.err'  # the files ``logs`` shows when a wait fails

    def __init__(self, env: dict, log_dir: Path) -> None:
        self.env, self.log_dir = env, log_dir
        self.children: dict[str, subprocess.Popen] = {}

    def start(self, name: str, *args: str, code: str | None = None,
              env: dict | None = None) -> subprocess.Popen:
        """Start ``python -m args`` (or ``python -c code args``); ``env`` adds variables."""
        command = [sys.executable, '-c', textwrap.dedent(code)] if code else \
            [sys.executable, '-m', *args]
        with open(self.log_dir / f'{name}.out', 'w') as out, \
                open(self.log_dir / f'{name}.err', 'w') as err:
            child = subprocess.Popen(command + (list(args) if code else []),
                                     env={**self.env, **(env or {})}, cwd=REPO, stdout=out,
                                     stderr=err, text=True)
        self.children[name] = child
        return child

    def output(self, name: str) -> str:
        return (self.log_dir / f'{name}.out').read_text()

    def logs(self) -> str:
        return '\n'.join(f'--- {path.name}\n{path.read_text()[-3000:]}'
                         for path in sorted(self.log_dir.glob(f'*{self.log_suffix}')))

    def wait(self, name: str, timeout_s: float) -> int:
        try:
            return self.children[name].wait(timeout_s)
        except subprocess.TimeoutExpired:
            pytest.fail(f'{name} did not finish within {timeout_s} s\n{self.logs()}')

    def stop(self, name: str, timeout_s: float = 10.0) -> int:
        """SIGTERM, as ros2 launch sends, and the exit code."""
        self.children[name].send_signal(signal.SIGTERM)
        return self.wait(name, timeout_s)

    def kill_all(self) -> None:
        for child in self.children.values():
            if child.poll() is None:
                child.kill()
                child.wait(10)


def domain_id(test_name: str) -> str:
    """
    Return a ROS_DOMAIN_ID for one test, spread over 1-99 by process and test name.

    Two tests may draw the same id (two pytest workers, say); each test's own Discovery
    Tag (``QRL_NAV_DDS_TAG``, in the shipped Cyclone config) still keeps them apart.
    """
    return str(1 + (os.getpid() + sum(map(ord, test_name))) % 99)


def node_env(test_name: str) -> dict:
    """Return the environment of one test's nodes: its own domain id and Discovery Tag."""
    env = dict(os.environ)
    env.pop('CYCLONEDDS_URI', None)  # every child selects the shipped loopback config
    env['ROS_DOMAIN_ID'] = domain_id(test_name)
    env['QRL_NAV_DDS_TAG'] = f'qrl_nav_nodes_{os.getpid()}_{test_name}'
    env['QRL_NAV_TRANSPORT'] = 'dds'
    env['PYTHONPATH'] = str(REPO) + os.pathsep + env.get('PYTHONPATH', '')
    return env


def wait_for(predicate, timeout_s: float, what: str, procs: Processes) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f'timed out after {timeout_s} s waiting for {what}\n{procs.logs()}')
        time.sleep(0.05)
