# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
What a subscription does with the bytes it takes, on both backends, before a callback runs.

A message on a DDS domain may come from anyone: a LaserScan of 10^7 rays, a length prefix
that claims gigabytes, bytes that are no message at all. Each subscription takes the
serialized bytes (rclpy ``raw=True``; the DDS backend's own take) and:

1. refuses a message larger than its ``max_bytes`` (``MAX_MESSAGE_BYTES``, 8 MiB, unless
   the node asks for less) before anything is decoded, so no Python object of a hostile
   size is ever built;
2. checks every length against the bytes (:func:`qrl_nav.transport.cdr.check_cdr`), then
   decodes; a decoder error is caught, so bad bytes cannot end ``spin``;
3. counts what it dropped and warns at most once per ``WARN_PERIOD_S`` per topic, with
   the count, so a flood cannot flood the log either.

``sender`` names the publisher as far as the backend knows it (see ``ros.py`` and
``dds.py``); it is a function, so that nothing is looked up unless a node logs it.
"""

from collections.abc import Callable
import time

from qrl_nav.errors import CdrError
from qrl_nav.transport.cdr import deserialize_checked

MAX_MESSAGE_BYTES = 8 * 2**20
WARN_PERIOD_S = 10.0
UNKNOWN_SENDER = 'unknown'


def decode_received(data: bytes, msg_type, type_name: str, max_bytes: int, deserialize):
    """
    Decode a received message, refusing it first when it is larger than ``max_bytes``.

    :param data: CDR bytes with the encapsulation header, as the middleware delivered them
    :param msg_type: the backend's message class
    :param type_name: its ROS name, e.g. ``'sensor_msgs/msg/LaserScan'``
    :param max_bytes: the largest message this subscription takes
    :param deserialize: the backend's decoder, ``(data, msg_type) -> msg``
    :return: the message
    :raises CdrError: for a message too large or bytes that do not encode ``type_name``
    """
    if len(data) > max_bytes:
        raise CdrError(f'{type_name}: {len(data):,} bytes, more than the {max_bytes:,} this '
                       'subscription takes')
    return deserialize_checked(data, msg_type, type_name, deserialize)


class Receiver:
    """Size check, CDR check, decode and callback of one subscription; drops counted."""

    def __init__(self, topic: str, msg_type, type_name: str, callback: Callable,
                 deserialize: Callable, warn: Callable[[str], None],
                 max_bytes: int | None = None, with_sender: bool = False) -> None:
        self.topic, self.msg_type, self.type_name = topic, msg_type, type_name
        self.callback, self.deserialize, self.warn = callback, deserialize, warn
        self.max_bytes = MAX_MESSAGE_BYTES if max_bytes is None else int(max_bytes)
        self.with_sender = with_sender
        self.received = 0
        self.dropped = 0
        self._warned_s = -WARN_PERIOD_S

    def __call__(self, data: bytes, sender: Callable[[], str]) -> None:
        """Decode ``data`` and run the callback, or count and (rarely) log the drop."""
        try:
            msg = decode_received(data, self.msg_type, self.type_name, self.max_bytes,
                                  self.deserialize)
        except CdrError as error:
            self.dropped += 1
            now_s = time.monotonic()
            if now_s - self._warned_s >= WARN_PERIOD_S:
                self._warned_s = now_s
                self.warn(f'{self.topic}: dropped a message from {sender()} '
                          f'({self.dropped} dropped so far): {error}')
            return
        self.received += 1
        if self.with_sender:
            self.callback(msg, sender)
        else:
            self.callback(msg)
