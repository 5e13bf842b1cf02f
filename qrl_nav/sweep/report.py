# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""What a sweep prints: the progress line, durations and the sweep's own overhead."""

import shutil
import sys
import time

PLAIN_EVERY_S = 60.0
"""Without a terminal, a progress line on every change or after this long."""


def format_duration(seconds: float | None) -> str:
    """Return e.g. '45s', '12m', '3h05m', '2d04h'; '?' when unknown."""
    if seconds is None:
        return '?'
    minutes = int(seconds // 60)
    if minutes < 1:
        return f'{int(seconds)}s'
    hours, minutes = divmod(minutes, 60)
    if hours < 1:
        return f'{minutes}m'
    days, hours = divmod(hours, 24)
    return f'{hours}h{minutes:02d}m' if days < 1 else f'{days}d{hours:02d}h'


def format_progress(progress: dict) -> str:
    """Return the progress line: runs done / running / failed / left, speed, time left."""
    eta = 'ETA measuring' if progress['eta_s'] is None else \
        f'ETA {format_duration(progress["eta_s"])}'
    if progress['running'] + progress['left'] == 0:
        eta = 'finished'
    speed = 'steps/s measuring' if progress['steps_per_s'] is None else \
        f'{progress["steps_per_s"]:.0f} steps/s'
    return (f'{progress["done"]}/{progress["total"]} done, {progress["running"]} running, '
            f'{progress["failed"]} failed, {progress["left"]} left | {speed} | {eta}')


class ProgressLine:
    """One line rewritten in place on a terminal; plain lines on change otherwise."""

    def __init__(self, stream=None) -> None:
        self.stream = stream or sys.stdout
        self.tty = self.stream.isatty()
        self.shown = False
        self.last_key, self.last_time = None, 0.0

    def update(self, text: str, key: object) -> None:
        if self.tty:
            width = shutil.get_terminal_size().columns - 1
            self.stream.write('\r' + text[:width] + '\x1b[K')
            self.shown = True
        elif key != self.last_key or time.monotonic() - self.last_time >= PLAIN_EVERY_S:
            self.stream.write(f'{time.strftime("%H:%M:%S")} {text}\n')
            self.last_key, self.last_time = key, time.monotonic()
        self.stream.flush()

    def message(self, text: str) -> None:
        """Print a line of its own (the progress line is redrawn below it)."""
        if self.shown:
            self.stream.write('\r\x1b[K')
            self.shown = False
        self.stream.write(text + '\n')
        self.stream.flush()

    def close(self) -> None:
        if self.shown:
            self.stream.write('\n')
            self.shown = False


def indent(text: str) -> str:
    """Indent every line of text by four spaces."""
    return '\n'.join('    ' + line for line in text.splitlines())


def overhead_summary(session: dict) -> str:
    """Summarise a session's overhead: Ray start, dispatch, process start-up."""
    tasks = session['tasks']
    ends = sorted(task['finished'] for task in tasks if task.get('finished'))
    dispatch = []
    for task in tasks:
        if task.get('started') is None:
            continue
        freed = [end for end in ends if end <= task['started']]
        dispatch.append(task['started'] - max([task['submitted'], *freed]))
    startups = [p['process_s'] - p['train_s'] - p['eval_s'] for task in tasks
                for p in task['processes'] if p['train_s'] is not None and p['eval_s']]

    def mean_max(values: list[float]) -> str:
        if not values:
            return 'n/a'
        return f'{sum(values) / len(values):.2f} s mean, {max(values):.2f} s max'

    return (f'overhead: Ray start {session["ray_start_s"]:.1f} s, shutdown '
            f'{session.get("ray_shutdown_s", 0.0):.1f} s; task dispatch (a free slot to the '
            f'task running) {mean_max(dispatch)}; process start-up (interpreter, imports, '
            f'set-up; training and evaluation excluded) {mean_max(startups)}')
