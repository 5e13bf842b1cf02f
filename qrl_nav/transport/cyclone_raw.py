# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The private cyclonedds names the DDS backend relies on, in one place.

cyclonedds' public ``DataWriter.write`` and ``DataReader.take`` serialise and deserialise
samples in Python, field by field; the backend hands CDR bytes it checked and encoded
itself (:mod:`.encode`, :mod:`.receive`) to the C layer instead. Public
``DataWriter.wait_for_acks`` of cyclonedds 11.0.1 raises AttributeError on a timeout (it
looks up ``Exception.DDS_RETCODE_TIMEOUT``), so the C call is made directly. Each of these
is a private name of cyclonedds 11.x (the version ``setup.py`` pins); ``PRIVATE_NAMES``
lists them and ``test/test_transport.py`` fails naming the one an upgrade removed.
"""

from cyclonedds import _clayer

PRIVATE_NAMES = ('cyclonedds._clayer.ddspy_write', 'cyclonedds._clayer.ddspy_take',
                 'DataWriter._ref', 'DataReader._ref', 'DataWriter._wait_for_acks')


def write(writer, data: bytes) -> int:
    """Write one sample's CDR bytes (with its encapsulation header); the DDS return code."""
    return _clayer.ddspy_write(writer._ref, data)


def take(reader, mask: int, count: int):
    """Take up to ``count`` samples as (bytes, sample info) pairs, or a negative DDS code."""
    return _clayer.ddspy_take(reader._ref, mask, count)


def wait_for_acks(writer, timeout_ns: int) -> int:
    """Wait for matched reliable readers' acknowledgements; 0, or a DDS return code."""
    return writer._wait_for_acks(writer._ref, timeout_ns)
