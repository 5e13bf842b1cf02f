# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Check serialized CDR against its type before any decoder sees it: every length must fit.

A CDR message carries its own lengths: a string or a sequence starts with a uint32 count,
and a decoder that believes a count of 2**31 allocates or loops for it. :func:`check_cdr`
walks the bytes of a ``msg_defs`` type as plain (XCDR1) CDR, as ROS 2 and rosbag2 store it::

    bytes 0-1   encapsulation: 00 00 big-endian CDR, 00 01 little-endian CDR
    bytes 2-3   options (ignored)
    then        the fields in order, each primitive aligned to min(its size, 8) bytes
                counted from byte 4; a string is uint32 n (the NUL included) + n bytes;
                a sequence uint32 n + n elements; a fixed array n elements

and checks, before reading past it, that each count fits the bytes left: n elements of a
primitive need n x its size, of a string at least 4 n, of a nested message at least n x
its smallest encoding. Every loop runs at most once per byte of the message, so the walk
takes time linear in its length and allocates nothing of the size a count claims. Then
:func:`deserialize_checked` hands the bytes to the backend's decoder
(``transport.deserialize``) and turns whatever that decoder raises into a
:class:`~qrl_nav.errors.CdrError` naming the type.
"""

import struct

from qrl_nav.errors import CdrError
from qrl_nav.transport.msg_defs import MSG_DEFINITIONS, parse_fields

PRIMITIVE_SIZES = {'bool': 1, 'byte': 1, 'char': 1, 'int8': 1, 'uint8': 1, 'int16': 2,
                   'uint16': 2, 'int32': 4, 'uint32': 4, 'float32': 4, 'int64': 8,
                   'uint64': 8, 'float64': 8}
ENCAPSULATION = {b'\x00\x00': '>', b'\x00\x01': '<'}
HEADER_BYTES = 4
MAX_ALIGNMENT = 8  # XCDR1


def _plan(type_name: str) -> list[tuple]:
    """Return ``(name, base type, array size, string capacity)`` of each field."""
    return [(spec.name, spec.base_type, spec.array_size, spec.string_capacity)
            for spec in parse_fields(type_name)]


PLANS = {type_name: _plan(type_name) for type_name in MSG_DEFINITIONS}


def _min_bytes(base_type: str) -> int:
    """Return the fewest bytes one value of a field type can take (alignment aside)."""
    if base_type == 'string':
        return 4
    if base_type in PRIMITIVE_SIZES:
        return PRIMITIVE_SIZES[base_type]
    return sum(4 if size == 0 else (size or 1) * _min_bytes(base)
               for _, base, size, _ in PLANS[base_type])


MIN_BYTES = {type_name: _min_bytes(type_name) for type_name in MSG_DEFINITIONS}


class _Cursor:
    """A read position in one message's bytes; offsets count from the encapsulation's end."""

    def __init__(self, data: bytes, type_name: str, order: str) -> None:
        self.data, self.type_name, self.order = data, type_name, order
        self.offset, self.end = 0, len(data) - HEADER_BYTES

    def fail(self, path: str, what: str) -> CdrError:
        return CdrError(f'{self.type_name}: {path} {what} at byte {self.offset + HEADER_BYTES}'
                        f' of {len(self.data)}')

    def align(self, size: int) -> None:
        step = min(size, MAX_ALIGNMENT)
        self.offset += -self.offset % step

    def take(self, count: int, size: int, path: str) -> int:
        """Skip ``count`` values of ``size`` bytes (aligned); return where they start."""
        if count:
            self.align(size)
        need = count * size
        if need > self.end - self.offset:
            raise self.fail(path, f'needs {count} x {size} = {need} bytes, '
                                  f'{max(0, self.end - self.offset)} are left')
        start = self.offset
        self.offset += need
        return start

    def uint32(self, path: str) -> int:
        start = self.take(1, 4, path) + HEADER_BYTES
        return struct.unpack_from(self.order + 'I', self.data, start)[0]


def _check_count(cursor: _Cursor, count: int, min_bytes: int, path: str) -> None:
    """Refuse a count whose elements cannot fit the bytes left, before looping over them."""
    if count * min_bytes > cursor.end - cursor.offset:
        raise cursor.fail(path, f'claims {count} elements (at least {count * min_bytes} '
                                f'bytes), {max(0, cursor.end - cursor.offset)} are left')


def _walk_string(cursor: _Cursor, capacity: int, path: str) -> None:
    length = cursor.uint32(path)
    if capacity and length > capacity + 1:
        raise cursor.fail(path, f'is {length - 1} bytes long, more than its bound {capacity}')
    cursor.take(length, 1, path)


def _walk(cursor: _Cursor, type_name: str, prefix: str) -> None:
    for name, base, size, capacity in PLANS[type_name]:
        path = prefix + name
        count = 1 if size is None else size or cursor.uint32(path)
        if base in PRIMITIVE_SIZES:
            cursor.take(count, PRIMITIVE_SIZES[base], path)
            continue
        _check_count(cursor, count, 4 if base == 'string' else MIN_BYTES[base], path)
        for index in range(count):
            item = path if size is None else f'{path}[{index}]'
            if base == 'string':
                _walk_string(cursor, capacity, item)
            else:
                _walk(cursor, base, item + '.')


def check_cdr(data: bytes, type_name: str) -> int:
    """
    Check that every length in a serialized message fits its bytes.

    :param data: CDR bytes with the 4-byte encapsulation header
    :param type_name: a key of ``MSG_DEFINITIONS``, e.g. ``'sensor_msgs/msg/LaserScan'``
    :return: the bytes the message takes (at most ``len(data)``; the rest is padding)
    :raises CdrError: naming the type, the field and the byte where a length runs out
    """
    if type_name not in PLANS:
        raise CdrError(f'{type_name!r} is not a type qrl_nav defines')
    order = ENCAPSULATION.get(bytes(data[:2]))
    if len(data) < HEADER_BYTES or order is None:
        found = bytes(data[:HEADER_BYTES]).hex() or 'nothing'
        raise CdrError(f'{type_name}: not plain CDR (starts {found}, expected an '
                       'encapsulation header 0000.... or 0001....)')
    cursor = _Cursor(data, type_name, order)
    _walk(cursor, type_name, '')
    return cursor.offset + HEADER_BYTES


def deserialize_checked(data: bytes, msg_type, type_name: str, deserialize):
    """
    Check ``data`` with :func:`check_cdr`, then decode it with ``deserialize``.

    :param data: CDR bytes with the encapsulation header
    :param msg_type: the backend's message class
    :param type_name: its ROS name
    :param deserialize: the backend's decoder, ``(data, msg_type) -> msg``
    :return: the message
    :raises CdrError: for bytes that do not encode a ``type_name``
    """
    data = bytes(data)
    check_cdr(data, type_name)
    try:
        return deserialize(data, msg_type)
    except Exception as error:  # a decoder fed bytes may raise anything; name the message
        raise CdrError(f'{type_name}: {len(data)} bytes do not decode '
                       f'({type(error).__name__}: {error})') from error
