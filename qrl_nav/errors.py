# SPDX-License-Identifier: Apache-2.0
"""Errors that the command line reports as one clear line instead of a traceback."""


class QrlNavError(Exception):
    """Base of every error that names a user's bad input (config, file, name)."""


class ConfigError(QrlNavError, ValueError):
    """A configuration key or value is wrong; the message names the key and what is allowed."""


class CheckpointError(QrlNavError):
    """A checkpoint or policy file is corrupt, missing or of another architecture."""


class BagError(QrlNavError):
    """A bag directory or MCAP file is missing, truncated or not a rosbag2 bag."""


class CdrError(QrlNavError, ValueError):
    """Serialized message bytes do not encode their type (a length runs past the end, ...)."""


def check_keys(values: dict, allowed: list[str], where: str) -> None:
    """Raise a ConfigError naming unknown keys of a config mapping and the allowed ones."""
    unknown = sorted(set(values) - set(allowed))
    if unknown:
        raise ConfigError(f'{where}unknown key(s) {unknown}; allowed: {allowed}')
