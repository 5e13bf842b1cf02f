# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""The rclpy-shaped pieces of a standalone DDS node: its logger, clock and timers."""

from collections.abc import Callable
import dataclasses
import sys
import time

from qrl_nav.errors import ConfigError
from qrl_nav.transport import common
from qrl_nav.transport import dds_msgs as msgs


class Logger:
    """
    Print ``[LEVEL] [epoch] [node]: message`` to stderr, like rcutils' default format.

    Takes rclpy's ``once`` and ``throttle_duration_sec`` keywords, keyed by call site.
    """

    def __init__(self, name: str):
        self.name = name
        self._last_s: dict[tuple, float] = {}

    def _log(self, level: str, message: str, once: bool = False,
             throttle_duration_sec: float | None = None) -> None:
        if once or throttle_duration_sec:
            caller = sys._getframe(2)
            site = (level, caller.f_code.co_filename, caller.f_lineno)
            now = time.monotonic()
            if site in self._last_s and (once or now - self._last_s[site]
                                         < throttle_duration_sec):
                return
            self._last_s[site] = now
        print(f'[{level}] [{time.time():.9f}] [{self.name}]: {message}', file=sys.stderr,
              flush=True)

    def debug(self, message: str, **kwargs) -> None:
        pass  # rcutils' default level is INFO

    def info(self, message: str, **kwargs) -> None:
        self._log('INFO', message, **kwargs)

    def warn(self, message: str, **kwargs) -> None:
        self._log('WARN', message, **kwargs)

    def warning(self, message: str, **kwargs) -> None:
        self._log('WARN', message, **kwargs)

    def error(self, message: str, **kwargs) -> None:
        self._log('ERROR', message, **kwargs)

    def fatal(self, message: str, **kwargs) -> None:
        self._log('FATAL', message, **kwargs)


@dataclasses.dataclass(frozen=True)
class TimePoint:
    """A point in time (rclpy's ``Time``: ``.nanoseconds``, ``.to_msg()``)."""

    nanoseconds: int

    def to_msg(self):
        return common.ns_to_time(self.nanoseconds, msgs.Time)


class Clock:
    """System time, or the latest ``/clock`` sample when the node has ``use_sim_time``."""

    def __init__(self, use_sim_time: bool = False):
        # rclpy's sim-time clock reads zero until the first /clock sample.
        self.sim_time_ns: int | None = 0 if use_sim_time else None

    def now(self) -> TimePoint:
        if self.sim_time_ns is not None:
            return TimePoint(self.sim_time_ns)
        return TimePoint(time.time_ns())


class Timer:
    """A periodic callback on the monotonic clock, run by ``spin``."""

    def __init__(self, period_s: float, callback: Callable):
        if not period_s > 0:
            raise ConfigError(f'timer period must be > 0 s, got {period_s}')
        self.period_ns = int(period_s * 1e9)
        self.callback = callback
        self.next_ns = time.monotonic_ns() + self.period_ns
        self.cancelled = False

    def cancel(self) -> None:
        self.cancelled = True

    def reset(self) -> None:
        self.cancelled = False
        self.next_ns = time.monotonic_ns() + self.period_ns
