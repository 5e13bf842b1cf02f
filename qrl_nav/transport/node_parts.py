# SPDX-License-Identifier: Apache-2.0
"""The rclpy-shaped pieces of a standalone DDS node: its parameters, logger and clock."""

import dataclasses
import sys
import time
from typing import Any

from qrl_nav.transport import common
from qrl_nav.transport import dds_msgs as msgs


@dataclasses.dataclass
class Parameter:
    """A declared parameter (rclpy's ``Parameter``: ``.name``, ``.value``)."""

    name: str
    value: Any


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
