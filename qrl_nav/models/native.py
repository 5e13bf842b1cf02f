# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Build small C libraries once per machine and load them only from a private cache.

The circuit kernel (``circuit_kernel.c``) and the fused Adam (``adam_kernel.c``) are
compiled on first use and kept under ``$QRL_NAV_CACHE`` (default
``$XDG_CACHE_HOME/qrl_nav`` or ``~/.cache/qrl_nav``), named by a hash of the source, the
compiler command and its version, the flags and the CPU. A name is predictable, so a
library found there is only loaded when it cannot have been planted:

- the cache folder is created ``0700``; an existing one must belong to this user and be
  writable by nobody else (no group or other write bit), else it is refused;
- a library must be a regular file (not a link) of this user, writable by nobody else;
- a build goes to a fresh private folder inside the cache first and is renamed over its
  final name in one atomic step, so no process ever loads a half-written file.

A refusal raises :class:`NativeUnavailable` with the path, its owner and mode and what to
do; callers fall back to their torch code, nothing is loaded. ``$CC`` may carry flags
(``CC='gcc -m64'``): it is split as a shell would (:func:`shlex.split`).
"""

import ctypes
import hashlib
import os
from pathlib import Path
import platform
import shlex
import shutil
import stat
import subprocess
import tempfile

PRIVATE_DIR_MODE = 0o700
LIBRARY_MODE = 0o755
UNSAFE_BITS = stat.S_IWGRP | stat.S_IWOTH
"""A folder or library writable by group or others could have been replaced."""


class NativeUnavailable(OSError):
    """A C library could not be built, or the cache holding it is not safe to load from."""


def cache_dir() -> Path:
    """Return where built libraries are kept (``$QRL_NAV_CACHE`` or ``~/.cache/qrl_nav``)."""
    root = os.environ.get('QRL_NAV_CACHE')
    if root:
        return Path(root)
    base = os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache'
    return Path(base) / 'qrl_nav'


def compiler() -> list[str] | None:
    """
    Return the C compiler command: ``$CC`` split like a shell would, else cc, gcc or clang.

    :return: the program and its flags, e.g. ``['gcc', '-m64']``; None when there is none
    :raises NativeUnavailable: for a ``$CC`` that a shell could not split (an open quote)
    """
    text = os.environ.get('CC', '').strip()
    if text:
        try:
            words = shlex.split(text)
        except ValueError as error:
            raise NativeUnavailable(f'$CC={text!r} does not split into words: {error}') from None
        return words or None
    for name in ('cc', 'gcc', 'clang'):
        if shutil.which(name):
            return [name]
    return None


def _uid() -> int:
    return os.geteuid()


def _refusal(path: Path, info: os.stat_result, kind: str) -> str | None:
    """Return why a folder or library of this stat may not be trusted, or None."""
    if info.st_uid != _uid():
        return (f'{kind} {path} belongs to uid {info.st_uid}, not to this user '
                f'(uid {_uid()})')
    if info.st_mode & UNSAFE_BITS:
        return (f'{kind} {path} is writable by group or others '
                f'(mode {stat.S_IMODE(info.st_mode):#o})')
    return None


def private_cache_dir() -> Path:
    """
    Return the cache folder, creating it ``0700``, after checking that it is safe.

    :return: the folder
    :raises NativeUnavailable: when it belongs to someone else, is writable by group or
        others, or is not a folder
    """
    folder = cache_dir()
    if not folder.exists():
        folder.parent.mkdir(parents=True, exist_ok=True)
        try:
            folder.mkdir(mode=PRIVATE_DIR_MODE)
        except FileExistsError:
            pass  # another process made it: checked below like any existing folder
    info = folder.stat()
    if not stat.S_ISDIR(info.st_mode):
        raise NativeUnavailable(f'the kernel cache {folder} is not a folder; set '
                                '$QRL_NAV_CACHE to a private folder')
    reason = _refusal(folder, info, 'the kernel cache')
    if reason:
        raise NativeUnavailable(f'{reason}: refusing to build or load C libraries there; '
                                f'`chmod 700 {folder}` if it is yours, or set $QRL_NAV_CACHE '
                                'to a private folder')
    return folder


def check_library(path: Path) -> None:
    """
    Raise :class:`NativeUnavailable` unless ``path`` is a library this user alone can write.

    :param path: a cached library
    """
    info = os.lstat(path)
    if not stat.S_ISREG(info.st_mode):
        raise NativeUnavailable(f'refusing to load {path}: not a regular file (a link?); '
                                'remove it and it is rebuilt on next use')
    reason = _refusal(path, info, 'the library')
    if reason:
        raise NativeUnavailable(f'refusing to load {reason}; remove it and it is rebuilt '
                                'on next use')


def library_path(stem: str, source: Path, cc: list[str], flags: tuple[str, ...],
                 cpu: str) -> Path:
    """
    Return the cache path of a library: ``<stem>_<hash>.so``.

    :param stem: e.g. ``'circuit_kernel'``
    :param source: the C file
    :param cc: the compiler command
    :param flags: the compiler flags
    :param cpu: what the build depends on of the CPU (see :func:`cpu_signature`)
    """
    version = subprocess.run([*cc, '--version'], capture_output=True, text=True, check=False)
    key = hashlib.sha256('\0'.join([source.read_text(), shlex.join(cc), version.stdout, *flags,
                                    platform.machine(), cpu]).encode())
    return cache_dir() / f'{stem}_{key.hexdigest()[:16]}.so'


def cpu_signature() -> str:
    """Return the CPU's model and feature flags (what -march=native compiles for)."""
    try:
        lines = Path('/proc/cpuinfo').read_text().splitlines()
    except OSError:
        return platform.processor()
    wanted = [line for line in lines if line.startswith(('model name', 'flags', 'Features'))]
    return '\n'.join(sorted(set(wanted)))


def compile_library(cc: list[str], flags: tuple[str, ...], source: Path,
                    path: Path) -> str | None:
    """
    Build ``source`` into ``path``: in a private folder first, then one atomic rename.

    :return: the compiler's complaint, or None when built
    """
    # mkdtemp makes a 0700 folder: nobody else can swap the file between build and rename
    with tempfile.TemporaryDirectory(dir=path.parent, prefix='.build-') as scratch:
        built = Path(scratch) / path.name
        result = subprocess.run([*cc, *flags, '-o', str(built), str(source), '-lm'],
                                capture_output=True, text=True, check=False)
        if result.returncode != 0:
            return result.stderr.strip() or f'{shlex.join(cc)} exited with {result.returncode}'
        os.chmod(built, LIBRARY_MODE)  # whatever the umask: never group-writable
        os.replace(built, path)
    return None


def build_and_load(stem: str, source: Path, flag_sets: list[tuple[str, ...]],
                   cpu: str = '') -> ctypes.CDLL:
    """
    Load a cached build of ``source``, building it first where there is none.

    :param stem: the libraries' name prefix
    :param source: the C file
    :param flag_sets: flags to try in order (e.g. native, then portable)
    :param cpu: the CPU signature the build depends on ('' when it does not)
    :return: the loaded library
    :raises NativeUnavailable: no compiler, every build failed, or an unsafe cache
    """
    cc = compiler()
    if cc is None:
        raise NativeUnavailable('no C compiler (cc, gcc or clang, or $CC) was found')
    if shutil.which(cc[0]) is None:
        raise NativeUnavailable(f'the C compiler {cc[0]!r} (from {shlex.join(cc)!r}) is not '
                                'an executable on PATH')
    private_cache_dir()
    errors = []
    for flags in flag_sets:
        path = library_path(stem, source, cc, flags, cpu)
        if os.path.lexists(path):
            break
        error = compile_library(cc, flags, source, path)
        if error is None:
            break
        errors.append(error)
    else:
        raise NativeUnavailable(f'{shlex.join(cc)} failed to build {source.name}:\n{errors[0]}')
    check_library(path)
    return ctypes.CDLL(str(path))
