# SPDX-License-Identifier: Apache-2.0
"""What the node shells share: drive parameters from the same dataclass, throttled logs."""

import math
import time

from qrl_nav.mdp.kinematics import DiffDrive

_DRIVE = DiffDrive()

WHEEL_PARAMETERS = ('wheel_radius_m', 'wheel_separation_m', 'wheel_speed_min_radps',
                    'wheel_speed_max_radps')


def declare_drive_parameters(node, names: tuple[str, ...] = WHEEL_PARAMETERS) -> DiffDrive:
    """
    Declare a node's drive parameters with :class:`DiffDrive`'s defaults.

    :param node: the node (either backend) that declares them
    :param names: the DiffDrive fields to expose as parameters
    :return: the DiffDrive the parameters describe
    """
    return DiffDrive(**{name: node.declare_parameter(name, getattr(_DRIVE, name)).value
                        for name in names})


class Throttle:
    """Let a message through at most once per ``period_s`` per key (throttled logging)."""

    def __init__(self, period_s: float = 1.0, clock=time.monotonic) -> None:
        self.period_s = period_s
        self.clock = clock
        self.last: dict[str, float] = {}

    def __call__(self, key: str) -> bool:
        now = self.clock()
        if now - self.last.get(key, -math.inf) < self.period_s:
            return False
        self.last[key] = now
        return True
