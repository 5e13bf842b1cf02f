# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
XCDR1 little-endian encoders of the ``msg_defs`` types, one generated function per type.

cyclonedds' ``IdlStruct.serialize`` walks a type field by field in Python: about 0.5 ms for
a LaserScan and an Odometry, most of sim_node's serialisation time per lockstep step.
:func:`encode` writes the same bytes in a few calls:

- the fixed-size fields between two variable-size ones (strings, sequences) are one
  ``struct.pack``; CDR pads each primitive to ``min(size, 8)`` bytes counted from the end
  of the 4-byte encapsulation, and that padding depends only on the offset mod 8 where the
  run starts, so each run has eight precompiled formats and picks one at run time;
- a ``float32[]`` or ``float64[]`` given as a numpy array is cast in one call (no
  ``tolist``), an ``array.array`` of the field's own type code (what rclpy's messages
  hold, and sim_node's scan) is copied as it is, any other sequence is packed element by
  element as cyclonedds does.

The bytes equal cyclonedds' own for every type (``test/test_encode.py``), so readers,
bags and the type hashes do not change.
"""

import array
import struct
import sys

import numpy as np

from qrl_nav.transport.msg_defs import MSG_DEFINITIONS, parse_fields

HEADER = b'\x00\x01\x00\x00'  # little-endian plain CDR, as rmw_cyclonedds writes it
CODES = {'bool': '?', 'byte': 'B', 'char': 'B', 'int8': 'b', 'uint8': 'B', 'int16': 'h',
         'uint16': 'H', 'int32': 'i', 'uint32': 'I', 'int64': 'q', 'uint64': 'Q',
         'float32': 'f', 'float64': 'd'}
SIZES = {code: struct.calcsize(code) for code in CODES.values()}
NUMPY_FLOATS = {'f': np.dtype('<f4'), 'd': np.dtype('<f8')}
LITTLE_ENDIAN = sys.byteorder == 'little'  # array.array holds native byte order
_UINT32 = struct.Struct('<I')
_ZEROS = bytes(8)


def _pad(out: bytearray, alignment: int) -> None:
    """Append the zeros that align the next value to ``alignment`` (after the header)."""
    out += _ZEROS[:(4 - len(out)) % alignment]


def _fixed_length(value, size: int, name: str):
    if len(value) != size:
        raise ValueError(f'{name}: a fixed array of {size} elements, got {len(value)}')
    return value


def _string(out: bytearray, value, capacity: int, name: str) -> None:
    if not isinstance(value, str):
        raise TypeError(f'{name}: expected a str, got {type(value).__name__}')
    if capacity and len(value) > capacity:
        raise ValueError(f'{name}: {len(value)} characters, over its bound of {capacity}')
    data = value.encode()
    _pad(out, 4)
    out += _UINT32.pack(len(data) + 1)
    out += data
    out += b'\0'


def _count(out: bytearray, value, bound: int, name: str) -> int:
    count = len(value)
    if bound and count > bound:
        raise ValueError(f'{name}: {count} elements, over its bound of {bound}')
    _pad(out, 4)
    out += _UINT32.pack(count)
    return count


def _primitive_sequence(out: bytearray, value, code: str, bound: int, name: str) -> None:
    count = _count(out, value, bound, name)
    if not count:
        return  # no element, so no element padding
    _pad(out, min(SIZES[code], 8))
    dtype = NUMPY_FLOATS.get(code)
    if dtype is not None and isinstance(value, np.ndarray):
        if value.ndim != 1:
            raise ValueError(f'{name}: expected a 1-D array, got shape {value.shape}')
        if value.dtype == dtype:
            cast = np.ascontiguousarray(value)
        else:
            with np.errstate(over='ignore'):
                cast = np.ascontiguousarray(value, dtype=dtype)
            # struct.pack refuses a finite value too large for float32, so this does too
            if not np.array_equal(np.isfinite(value), np.isfinite(cast)):
                raise OverflowError(f'{name}: a value too large for float32')
        out += cast.tobytes()
    elif isinstance(value, array.array) and value.typecode == code and LITTLE_ENDIAN:
        out += value.tobytes()
    else:
        out += struct.pack(f'<{count}{code}', *value)


class _Generator:
    """Write the source of one type's encoder: runs of fixed fields, then calls."""

    def __init__(self, constants: dict) -> None:
        self.constants = constants  # the generated code's globals: formats go in here
        self.lines: list[str] = []
        self.run: list[tuple[str, int, str]] = []  # (code, count, argument expression)

    def constant(self, value) -> str:
        name = f'_C{len(self.constants)}'
        self.constants[name] = value
        return name

    def flush(self) -> None:
        if not self.run:
            return
        formats = []
        for start in range(8):
            offset, parts = start, ['<']
            for code, count, _ in self.run:
                padding = -offset % min(SIZES[code], 8)
                parts.append(f'{padding}x{count}{code}' if padding else f'{count}{code}')
                offset += padding + count * SIZES[code]
            formats.append(struct.Struct(''.join(parts)))
        arguments = ', '.join(argument for _, _, argument in self.run)
        self.lines.append(f'out += {self.constant(formats)}[(len(out) - 4) & 7]'
                          f'.pack({arguments})')
        self.run = []

    def fields(self, type_name: str, expression: str, path: str) -> None:
        for spec in parse_fields(type_name):
            self.field(spec, f'{expression}.{spec.name}', f'{path}{spec.name}')

    def field(self, spec, expression: str, path: str) -> None:
        base, size = spec.base_type, spec.array_size
        if base in CODES and size != 0:  # a primitive or a fixed array of them
            code = CODES[base]
            if size is None:
                self.run.append((code, 1, expression))
            else:
                self.run.append((code, size, f'*_fixed_length({expression}, {size}, {path!r})'))
        elif size == 0:
            self.flush()
            self.sequence(spec, expression, path)
        elif size is not None:  # a fixed array of strings or messages: each in turn
            self.flush()
            self.lines.append(f'_fixed_length({expression}, {size}, {path!r})')
            for index in range(size):
                self.single(spec, f'{expression}[{index}]', f'{path}[{index}]')
        else:
            self.single(spec, expression, path)

    def single(self, spec, expression: str, path: str) -> None:
        if spec.base_type == 'string':
            self.flush()
            self.lines.append(f'_string(out, {expression}, {spec.string_capacity}, {path!r})')
        elif spec.base_type in CODES:
            self.run.append((CODES[spec.base_type], 1, expression))
        else:
            self.fields(spec.base_type, expression, f'{path}.')

    def sequence(self, spec, expression: str, path: str) -> None:
        base, bound = spec.base_type, spec.sequence_bound
        if base in CODES:
            self.lines.append(f'_primitive_sequence(out, {expression}, {CODES[base]!r}, '
                              f'{bound}, {path!r})')
            return
        self.lines.append(f'_count(out, {expression}, {bound}, {path!r})')
        if base == 'string':
            self.lines.append(f'for item in {expression}: '
                              f'_string(out, item, {spec.string_capacity}, {path!r})')
        else:
            self.lines.append(f'for item in {expression}: {_function_name(base)}(item, out)')


def _function_name(type_name: str) -> str:
    return 'encode_' + type_name.replace('/', '_')


def _compile_all() -> dict[str, object]:
    namespace = {'_fixed_length': _fixed_length, '_string': _string, '_count': _count,
                 '_primitive_sequence': _primitive_sequence}
    sources = []
    for type_name in MSG_DEFINITIONS:
        generator = _Generator(namespace)
        generator.fields(type_name, 'msg', '')
        generator.flush()
        body = '\n    '.join(generator.lines or ['pass'])
        sources.append(f'def {_function_name(type_name)}(msg, out):\n    {body}\n')
    exec(compile('\n'.join(sources), __name__ + '.<generated>', 'exec'), namespace)
    return {type_name: namespace[_function_name(type_name)] for type_name in MSG_DEFINITIONS}


ENCODERS = _compile_all()


def encode(msg) -> bytes:
    """
    Serialize a ``dds_msgs`` message to CDR with its encapsulation header.

    :param msg: a message of a ``msg_defs`` type (``msg.ros_type_name``); sequence fields
        may hold lists, tuples or numpy arrays.
    :return: XCDR1 little-endian bytes, equal to cyclonedds' ``msg.serialize()``.
    :raises ValueError, TypeError, OverflowError, struct.error: for a field that does
        not fit its type (the message names the field where it can).
    """
    out = bytearray(HEADER)
    ENCODERS[msg.ros_type_name](msg, out)
    return bytes(out)
