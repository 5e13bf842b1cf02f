# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
What the node shells share: parameter tables, their main loop, throttled logs.

Parameters: each node has one table ``{name: Param}``; :func:`declare_parameters`
declares every entry once, with its default (taken from the library's dataclasses:
DiffDrive, FeatureConfig, TrainConfig, DDPGConfig) and a descriptor, so ``ros2 param
describe`` says what it is, its unit and range, and whether it can change while the node
runs (``live``; all others are read-only: the node reads them at start).
"""

from collections.abc import Callable
import dataclasses
import math
import sys
import time
from typing import Any

from qrl_nav import transport
from qrl_nav.errors import QrlNavError
from qrl_nav.mdp.features import FeatureConfig
from qrl_nav.mdp.kinematics import DiffDrive

_DRIVE = DiffDrive()


@dataclasses.dataclass(frozen=True)
class Param:
    """
    One node parameter: default, what it means, its bounds, whether it can change live.

    :param default: the default value; its type is the parameter's (ints widen to floats)
    :param description: what it is, with its unit
    :param low: inclusive lower bound of a number, or None
    :param high: inclusive upper bound of a number, or None
    :param choices: the allowed strings (empty: any)
    :param live: True where ``ros2 param set`` takes effect while the node runs
    """

    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    live: bool = False

    def descriptor(self) -> transport.Descriptor:
        return transport.Descriptor(self.description, read_only=not self.live, low=self.low,
                                    high=self.high, choices=tuple(self.choices))


def declare_parameters(node: transport.Node, table: dict[str, Param]) -> dict[str, Any]:
    """
    Declare every parameter of a table once; return their values (command line or default).

    :param node: the node (either backend)
    :param table: ``{name: Param}``; dotted names (``ddpg.gamma``) group as in YAML files
    :return: ``{name: value}``
    """
    return {name: node.declare_parameter(name, param.default, param.descriptor()).value
            for name, param in table.items()}


def on_live_change(node: transport.Node, setters: dict[str, Callable[[Any], None]]) -> None:
    """
    Apply run-time changes (``ros2 param set``) of a node's live parameters.

    :param node: the node whose table marked these parameters ``live``
    :param setters: ``{name: function taking the new value}``
    """
    def changed(parameters: list) -> None:
        for parameter in parameters:
            if parameter.name in setters:
                setters[parameter.name](parameter.value)

    node.add_post_set_parameters_callback(changed)


DRIVE_PARAMETERS = {
    'wheel_radius_m': Param(_DRIVE.wheel_radius_m, 'wheel radius (m)', 0.001, 1.0),
    'wheel_separation_m': Param(_DRIVE.wheel_separation_m,
                                'distance between the two drive wheels (m)', 0.01, 5.0),
    'base_radius_m': Param(_DRIVE.base_radius_m,
                           'radius of the robot footprint, for contact and resets (m)',
                           0.01, 5.0),
    'wheel_speed_min_radps': Param(_DRIVE.wheel_speed_min_radps,
                                   'lowest wheel speed a command is clipped to (rad/s)',
                                   -100.0, 100.0),
    'wheel_speed_max_radps': Param(_DRIVE.wheel_speed_max_radps,
                                   'highest wheel speed a command is clipped to (rad/s)',
                                   -100.0, 100.0),
}
WHEEL_PARAMETERS = {name: param for name, param in DRIVE_PARAMETERS.items()
                    if name != 'base_radius_m'}
MAX_RANGE = Param(FeatureConfig.max_range_m,
                  "LiDAR range that maps to feature 1.0 (m); the policy's training value",
                  0.1, 100.0)


def drive_from(values: dict[str, Any]) -> DiffDrive:
    """Return the DiffDrive of a node's declared drive parameters (the others default)."""
    return DiffDrive(**{name: values[name] for name in DRIVE_PARAMETERS if name in values})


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
    try:
        node = make_node()
    except QrlNavError as error:  # a bad parameter or policy: one line, not a traceback
        transport.try_shutdown()
        print(f'{getattr(make_node, "__name__", "node")}: error: {error}', file=sys.stderr)
        raise SystemExit(2) from None
    try:
        transport.spin(node)
    except (KeyboardInterrupt, transport.ExternalShutdownException, *stop):
        pass
    finally:
        node.destroy_node()
        transport.try_shutdown()
