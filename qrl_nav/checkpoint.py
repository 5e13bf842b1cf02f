# SPDX-License-Identifier: Apache-2.0
"""Checkpoints and policy files: atomic writes, and errors that name the file and the mismatch.

A *checkpoint* (`checkpoint.pt` in a run directory) holds everything to resume a run
exactly. A *policy* (`policy.pt`, or a shipped `qrl_nav/policies/<name>.pt`) holds one
actor and what it needs to run: its model name, feature scaling and action bounds.
"""

import os
from pathlib import Path
import pickle
import zipfile

import torch
from torch import nn

from qrl_nav.errors import CheckpointError

POLICY_FORMAT = 'qrl_nav.policy'
CHECKPOINT_FORMAT = 'qrl_nav.checkpoint'
FORMAT_VERSION = 1
POLICY_DIR = Path(__file__).parent / 'policies'

MODEL_OPTIONS = {'feature_scaling': 'raw', 'circuit_actor_output': 'linear',
                 'circuit_layer0': 'rotations', 'circuit_encoding': 'xyz'}
"""Choices that change what an architecture computes, with the value files without them had.

These are not the defaults of new runs (``TrainConfig``'s): ``circuit_layer0`` is
'entangled' there, while every file written before the option existed ran 'rotations'."""


def atomic_save(payload: dict, path: str | Path) -> None:
    """Write with torch.save to a temporary file and rename, so a kill never leaves half a file."""
    path = Path(path)
    tmp = path.with_name(path.name + '.tmp')
    torch.save(payload, tmp)
    os.replace(tmp, path)


def load_file(path: str | Path, expected_format: str) -> dict:
    """Load a file written by `atomic_save` and check its format tag."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f'{path}: no such file')
    try:
        payload = torch.load(path, map_location='cpu', weights_only=False)
    except (RuntimeError, EOFError, pickle.UnpicklingError, zipfile.BadZipFile,
            ValueError, AttributeError) as error:
        raise CheckpointError(f'{path}: corrupt or not a qrl_nav file ({error})') from None
    if not isinstance(payload, dict) or payload.get('format') != expected_format:
        found = payload.get('format') if isinstance(payload, dict) else type(payload).__name__
        raise CheckpointError(f'{path}: expected a {expected_format} file, found {found!r}')
    if payload.get('version') != FORMAT_VERSION:
        raise CheckpointError(f'{path}: format version {payload.get("version")} is not '
                              f'{FORMAT_VERSION}')
    # a file from before a model option existed ran that option's MODEL_OPTIONS value
    section = 'config' if expected_format == CHECKPOINT_FORMAT else 'metadata'
    if isinstance(payload.get(section), dict):
        payload[section] = {**MODEL_OPTIONS, **payload[section]}
    return payload


def load_weights(module: nn.Module, state_dict: dict, source: str) -> None:
    """Load a state dict, turning shape and key mismatches into a CheckpointError."""
    try:
        module.load_state_dict(state_dict)
    except RuntimeError as error:
        first = str(error).strip().splitlines()[0]
        raise CheckpointError(f'{source}: weights do not fit {module.model_name}: {first}') \
            from None


def model_options(values: dict) -> dict:
    """Pick the model options out of a config or policy metadata, defaults filled in."""
    return {key: values.get(key, default) for key, default in MODEL_OPTIONS.items()}


def save_policy(path: str | Path, actor: nn.Module, **metadata: object) -> None:
    """Write a deployable policy: the actor's weights and how to rebuild it."""
    atomic_save({'format': POLICY_FORMAT, 'version': FORMAT_VERSION,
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
