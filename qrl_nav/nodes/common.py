# SPDX-License-Identifier: Apache-2.0
"""What the node shells share: their main loop, drive parameters, throttled logs."""

from collections.abc import Callable
import math
import time

from qrl_nav import transport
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


def run_node(make_node: Callable[[], transport.Node], args: list[str] | None = None,
             stop: tuple[type[BaseException], ...] = ()) -> None:
    """
    Run a node as Jazzy's ``main()`` does: spin until Ctrl-C or SIGTERM, then clean up.

    :param make_node: builds the node (after ``transport.init``, which reads --ros-args)
    :param args: the command line (``sys.argv`` when None)
    :param stop: further exceptions that end spinning normally (a finished run)
    """
    transport.init(args)
    node = make_node()
    try:
        transport.spin(node)
    except (KeyboardInterrupt, transport.ExternalShutdownException, *stop):
        pass
    finally:
        node.destroy_node()
        transport.try_shutdown()
