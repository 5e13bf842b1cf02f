# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Checkpoints and policy files: atomic writes, safe loads, errors that name the file.

A *checkpoint* (`checkpoint.pt` in a run directory) holds everything to resume a run
exactly. A *policy* (`policy.pt`, or a shipped `qrl_nav/policies/<name>.pt`) holds one
actor and what it needs to run: its model name, model options and action bounds.

Files may come from someone else, so they are read with ``torch.load(weights_only=True)``:
tensors, numbers, strings, lists, tuples and dicts only, never a pickled object whose
loading could run code. Numpy arrays (the replay buffer, the last observation) are
stored as tensors for that reason. Checkpoints of format version 1 pickled numpy arrays:
they are refused with a message naming :func:`upgrade_file` (``qrl-nav checkpoint
upgrade``), which converts a file its owner trusts once.
"""

import os
from pathlib import Path
import pickle
import zipfile

import numpy as np
import torch
from torch import nn

from qrl_nav.errors import CheckpointError

POLICY_FORMAT = 'qrl_nav.policy'
CHECKPOINT_FORMAT = 'qrl_nav.checkpoint'
FORMAT_VERSIONS = {POLICY_FORMAT: 1, CHECKPOINT_FORMAT: 2}
POLICY_DIR = Path(__file__).resolve().parents[1] / 'policies'
UPGRADE_HINT = ('if you trust the file, convert it once with `qrl-nav checkpoint upgrade '
                '{path}`')


def to_safe(value):
    """Return ``value`` with numpy arrays as tensors and numpy scalars as Python numbers."""
    if isinstance(value, np.ndarray):
        return torch.from_numpy(np.array(value))  # a copy: the file owns its data
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {key: to_safe(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(to_safe(item) for item in value)
    return value


def atomic_save(payload: dict, path: str | Path) -> None:
    """Write with torch.save to a temporary file and rename, so a kill never leaves half a file."""
    path = Path(path)
    tmp = path.with_name(path.name + '.tmp')
    torch.save(to_safe(payload), tmp)
    os.replace(tmp, path)


def _read(path: Path, trusted: bool) -> dict:
    try:
        return torch.load(path, map_location='cpu', weights_only=not trusted)
    except pickle.UnpicklingError as error:
        if 'unsupported global' in str(error).lower():  # a class or function, not data
            raise CheckpointError(
                f'{path}: refused: it holds pickled objects other than tensors and plain '
                f'data, whose loading could run code. A qrl_nav checkpoint of format '
                f'version 1 does (numpy arrays); {UPGRADE_HINT.format(path=path)}') from None
        raise CheckpointError(f'{path}: corrupt or not a qrl_nav file ({error})') from None
    except (RuntimeError, EOFError, zipfile.BadZipFile, ValueError, AttributeError,
            KeyError, IndexError, TypeError) as error:
        raise CheckpointError(f'{path}: corrupt or not a qrl_nav file ({error})') from None


def load_file(path: str | Path, expected_format: str) -> dict:
    """
    Load a file written by :func:`atomic_save` without running code; check its format.

    :param path: the file
    :param expected_format: :data:`POLICY_FORMAT` or :data:`CHECKPOINT_FORMAT`
    :return: the payload
    :raises CheckpointError: naming the file, for a missing, corrupt, unsafe or mismatched one
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f'{path}: no such file')
    payload = _read(path, trusted=False)
    if not isinstance(payload, dict) or payload.get('format') != expected_format:
        found = payload.get('format') if isinstance(payload, dict) else type(payload).__name__
        raise CheckpointError(f'{path}: expected a {expected_format} file, found {found!r}')
    if payload.get('version') != FORMAT_VERSIONS[expected_format]:
        raise CheckpointError(f'{path}: format version {payload.get("version")} is not '
                              f'{FORMAT_VERSIONS[expected_format]}')
    # a file from before a model option existed ran that option's MODEL_OPTIONS value
    section = 'config' if expected_format == CHECKPOINT_FORMAT else 'metadata'
    if isinstance(payload.get(section), dict):
        payload[section] = {**MODEL_OPTIONS, **payload[section]}
    return payload


def upgrade_file(path: str | Path) -> str:
    """
    Convert a trusted checkpoint of format version 1 to version 2, in place.

    This is the one place that unpickles arbitrary objects: call it only on a file you
    trust (your own run). It loads the file with ``weights_only=False``, stores its numpy
    arrays as tensors, and replaces the file atomically; the resumed run is unchanged.

    :param path: a checkpoint (``checkpoint.pt``) or its run directory
    :return: what was done, for the user
    :raises CheckpointError: for a file that is not a qrl_nav checkpoint
    """
    path = Path(path)
    if path.is_dir():
        path = path / 'checkpoint.pt'
    if not path.is_file():
        raise CheckpointError(f'{path}: no such file')
    payload = _read(path, trusted=True)
    if not isinstance(payload, dict) or payload.get('format') != CHECKPOINT_FORMAT:
        raise CheckpointError(f'{path}: not a qrl_nav checkpoint')
    version = payload.get('version')
    if version == FORMAT_VERSIONS[CHECKPOINT_FORMAT]:
        return f'{path}: already format version {version}; nothing to do'
    if version != 1:
        raise CheckpointError(f'{path}: cannot upgrade format version {version}')
    atomic_save({**payload, 'version': FORMAT_VERSIONS[CHECKPOINT_FORMAT]}, path)
    return f'{path}: converted from format version 1 to 2 (numpy arrays stored as tensors)'


def load_weights(module: nn.Module, state_dict: dict, source: str) -> None:
    """Load a state dict, turning shape and key mismatches into a CheckpointError."""
    try:
        module.load_state_dict(state_dict)
    except RuntimeError as error:
        first = str(error).strip().splitlines()[0]
        raise CheckpointError(f'{source}: weights do not fit {module.model_name}: {first}') \
            from None


MODEL_OPTIONS = {'feature_scaling': 'raw', 'circuit_actor_output': 'linear',
                 'circuit_layer0': 'rotations', 'circuit_encoding': 'xyz'}
"""Choices that change what an architecture computes, with the value files without them had.

These are not the defaults of new runs (``TrainConfig``'s): ``circuit_layer0`` is
'entangled' there, while every file written before the option existed ran 'rotations'."""


def model_options(values: dict) -> dict:
    """Pick the model options out of a config or policy metadata, defaults filled in."""
    return {key: values.get(key, default) for key, default in MODEL_OPTIONS.items()}


def save_policy(path: str | Path, actor: nn.Module, **metadata: object) -> None:
    """Write a deployable policy: the actor's weights and how to rebuild it."""
    atomic_save({'format': POLICY_FORMAT, 'version': FORMAT_VERSIONS[POLICY_FORMAT],
                 'model_name': actor.model_name, 'actor': actor.state_dict(),
                 'metadata': dict(metadata)}, path)


def resolve_policy(name_or_path: str) -> Path:
    """Find a policy file from a shipped name (`q_8_5_3x3`), a run directory or a path."""
    path = Path(name_or_path)
    if path.is_dir():
        path = path / 'policy.pt'
    if path.is_file():
        return path
    shipped = POLICY_DIR / f'{name_or_path}.pt'
    if shipped.is_file():
        return shipped
    raise CheckpointError(f'{name_or_path!r} is neither a policy file, a run directory nor a '
                          f'shipped policy; shipped: {shipped_policies()}')


def shipped_policies() -> list[str]:
    return sorted(p.stem for p in POLICY_DIR.glob('*.pt'))


def load_policy(name_or_path: str, expected_model: str | None = None) -> tuple[nn.Module, dict]:
    """Rebuild an actor from a policy file; returns (actor in eval mode, metadata)."""
    from qrl_nav.models.zoo import build_actor_critic

    path = resolve_policy(name_or_path)
    payload = load_file(path, POLICY_FORMAT)
    model_name = payload['model_name']
    if expected_model is not None and expected_model != model_name:
        raise CheckpointError(f'{path}: holds a {model_name} policy, expected {expected_model}')
    metadata = payload.get('metadata', {})
    actor, _ = build_actor_critic(
        model_name, **model_options(metadata),
        action_low=metadata.get('action_low', 0.0), action_high=metadata.get('action_high', 10.0))
    load_weights(actor, payload['actor'], str(path))
    actor.eval()
    return actor, metadata
