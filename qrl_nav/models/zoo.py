# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Model names -> actor and critic modules, and the ``qrl-nav models`` command.

Names (paper, Table 1): ``q_<qubits>_<layers>`` (circuit only), ``h_<qubits>_<layers>``
(linear pre-layer + circuit), ``c_<hidden1>_<hidden2>`` (two hidden ReLU layers).

Choices the paper leaves open, made here and named:

- Actions: CleanRL's ``action_bias + action_scale * y`` with scale (high - low) / 2 and
  bias (high + low) / 2; y = tanh(...) for MLPs, y = w_i <Z_i> for circuits (the actor is
  not clipped: exploration clips, see ``qrl_nav.learner.ddpg``).
- ``circuit_actor_output``: 'linear' is the paper's ``y = w_i <Z_i>``, which leaves [-1, 1]
  once an output weight grows past 1; 'tanh' squashes it, ``y = tanh(w_i <Z_i>)``, as
  CleanRL's actor does. Classical actors always end in tanh.
- Critics of every family see the action rescaled to [-1, 1], ``(a - bias) / scale``.
- Circuit weights and encoding lambdas ~ N(0, 1) (paper sec. 4: "the same N(0, 1)
  distribution is also used for the weight initialization"); output scaling weights
  start at ``OUTPUT_INIT`` = 1, so an untrained circuit's actions span the full range.
- ``circuit_layer0``: 'entangled' (default) ends layer 0, RX RY RZ on every qubit, with the
  CZ ring as every layer (the paper's text); 'rotations' omits that ring, the circuit run
  before the Table 1 sweep. Files written before the option existed load as 'rotations'
  (``qrl_nav.checkpoint.MODEL_OPTIONS``).
- ``circuit_encoding``: encoding position k rotates about X, Y, Z, X, ... ('xyz', default:
  neighbouring rotations never collapse), or about one axis ('x': angle embedding with RX,
  'y', 'z'). Both options change the gates, not the weights (:mod:`qrl_nav.models.circuit`).
- ``feature_scaling``: 'raw' feeds the features as they are (LiDAR and speeds in [0, 1],
  yaw in [-pi, pi], normalised actions in [-1, 1]), which learned in FINDINGS; 'pi' maps
  every input linearly from its known bounds to [-pi, pi], which did not.
"""

import argparse
from dataclasses import dataclass
import json
import math
import re

import torch
from torch import nn

from qrl_nav.errors import ConfigError
from qrl_nav.models.circuit import (
    DEFAULT_ENCODING,
    DEFAULT_LAYER0,
    ENCODING_CHOICES,
    LAYER0_CHOICES,
    ReuploadingCircuit,
)
from qrl_nav.models.classical import ClassicalActor, ClassicalCritic
from qrl_nav.models.heads import ACTOR_OUTPUTS as CIRCUIT_ACTOR_OUTPUTS
from qrl_nav.models.heads import QuantumActor, QuantumCritic
from qrl_nav.models.hybrid import hybrid_actor, hybrid_critic

PAPER_MODELS = ('q_4_3', 'q_4_5', 'q_8_3', 'q_8_5', 'h_4_3', 'h_4_5', 'h_8_3', 'h_8_5',
                'c_7_7', 'c_10_10', 'c_12_12', 'c_16_16', 'c_256_256')
"""The 13 architectures of the paper's Table 1."""

FAMILIES = {'q': 'quantum', 'h': 'hybrid', 'c': 'classical'}
NAME_PATTERNS = ('q_<qubits>_<layers>', 'h_<qubits>_<layers>', 'c_<hidden1>_<hidden2>')
_NAME_RE = re.compile(r'^([qhc])_(\d+)_(\d+)$')

MAX_QUBITS = 20
"""Largest circuit the state-vector simulator is asked to hold (2**20 amplitudes)."""

FEATURE_SCALINGS = ('raw', 'pi')
OUTPUT_INIT = 1.0
CIRCUIT_CHOICES = {'circuit_actor_output': CIRCUIT_ACTOR_OUTPUTS,
                   'circuit_layer0': LAYER0_CHOICES, 'circuit_encoding': ENCODING_CHOICES}
"""The named circuit options of :func:`build_actor_critic` and their allowed values."""
"""Initial value of the circuits' output scaling weights."""

OBS_LOW = (0.0, 0.0, 0.0, -math.pi, 0.0, 0.0)
OBS_HIGH = (1.0, 1.0, 1.0, math.pi, 1.0, 1.0)
"""Bounds of the six features (``qrl_nav.mdp.features``): 3 LiDAR, yaw, linear, angular speed."""


@dataclass(frozen=True)
class ModelSpec:
    """A parsed model name."""

    name: str  # e.g. 'q_8_5'
    family: str  # 'quantum', 'hybrid' or 'classical'
    qubits: int = 0  # circuit width (0 for classical)
    layers: int = 0  # re-uploading layers (0 for classical)
    hidden: tuple[int, ...] = ()  # hidden layer widths (classical only)


def _name_error(name: object, reason: str) -> ConfigError:
    families = ', '.join(f'{key}_ = {family}' for key, family in FAMILIES.items())
    examples = ', '.join(PAPER_MODELS[::4])
    return ConfigError(f'model {name!r}: {reason}; families: {families}; '
                       f'patterns: {", ".join(NAME_PATTERNS)} (e.g. {examples})')


def parse_model_name(name: str) -> ModelSpec:
    """
    Parse a model name such as ``q_8_5``, ``h_4_3`` or ``c_256_256``.

    :param name: the model name
    :return: its specification
    :raises ConfigError: for an unknown family, a malformed name or impossible sizes
    """
    match = _NAME_RE.match(name) if isinstance(name, str) else None
    if match is None:
        raise _name_error(name, 'unknown model name')
    key, first, second = match.group(1), int(match.group(2)), int(match.group(3))
    family = FAMILIES[key]
    if family == 'classical':
        if first < 1 or second < 1:
            raise _name_error(name, 'hidden layer widths must be >= 1')
        return ModelSpec(name=name, family=family, hidden=(first, second))
    if not 2 <= first <= MAX_QUBITS:
        raise _name_error(name, f'qubits must be in 2..{MAX_QUBITS} (the actor measures two), '
                                f'got {first}')
    if second < 1:
        raise _name_error(name, f'layers must be >= 1, got {second}')
    return ModelSpec(name=name, family=family, qubits=first, layers=second)


class FeatureScaling(nn.Module):
    """Fixed affine map of each input from its bounds [low, high] to [-pi, pi]."""

    def __init__(self, low: tuple[float, ...], high: tuple[float, ...],
                 dtype: torch.dtype = torch.float32) -> None:
        """
        Store the bounds.

        :param low: lower bound per feature
        :param high: upper bound per feature, each above its lower bound
        :param dtype: buffer dtype
        """
        super().__init__()
        low_t = torch.tensor(low, dtype=dtype)
        high_t = torch.tensor(high, dtype=dtype)
        if low_t.shape != high_t.shape or bool((high_t <= low_t).any()):
            raise ConfigError(f'feature bounds must satisfy low < high, got {low} / {high}')
        self.register_buffer('low', low_t)
        self.register_buffer('factor', 2.0 * math.pi / (high_t - low_t))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """
        Rescale a batch.

        :param x: (B, n) features
        :return: (B, n) in [-pi, pi] where x is within the bounds
        """
        return (x - self.low) * self.factor - math.pi


def _scalings(feature_scaling: str, obs_dim: int, action_dim: int,
              dtype: torch.dtype) -> tuple[nn.Module | None, nn.Module | None]:
    """Actor and critic input scaling modules for a ``feature_scaling`` choice."""
    if feature_scaling not in FEATURE_SCALINGS:
        raise ConfigError(f'feature_scaling: {feature_scaling!r} is not one of '
                          f'{list(FEATURE_SCALINGS)}')
    if feature_scaling == 'raw':
        return None, None
    if obs_dim != len(OBS_LOW):
        raise ConfigError(f"feature_scaling 'pi' knows the bounds of {len(OBS_LOW)} features, "
                          f'got obs_dim={obs_dim}')
    actor_scaling = FeatureScaling(OBS_LOW, OBS_HIGH, dtype)
    critic_scaling = FeatureScaling(OBS_LOW + (-1.0,) * action_dim,
                                    OBS_HIGH + (1.0,) * action_dim, dtype)
    return actor_scaling, critic_scaling


def check_circuit_choices(values: dict[str, object]) -> None:
    """
    Refuse named circuit options with values outside :data:`CIRCUIT_CHOICES`.

    :param values: option name -> value
    :raises ConfigError: naming the option, its value and the allowed ones
    """
    for key, value in values.items():
        if value not in CIRCUIT_CHOICES[key]:
            raise ConfigError(f'{key}: {value!r} is not one of {list(CIRCUIT_CHOICES[key])}')


def build_actor_critic(name: str, *, obs_dim: int = 6, action_dim: int = 2,
                       action_low: float = 0.0, action_high: float = 10.0,
                       dtype: torch.dtype = torch.float32, feature_scaling: str = 'raw',
                       generator: torch.Generator | None = None, compile: bool = False,
                       circuit_actor_output: str = 'linear',
                       circuit_layer0: str = DEFAULT_LAYER0,
                       circuit_encoding: str = DEFAULT_ENCODING,
                       **circuit_options: object) -> tuple[nn.Module, nn.Module]:
    """
    Build the actor and critic of a named architecture.

    :param name: model name (see :func:`parse_model_name`)
    :param obs_dim: observation size (the paper's 6 features)
    :param action_dim: action size (left and right wheel speed)
    :param action_low: lower action bound (rad/s)
    :param action_high: upper action bound (rad/s)
    :param dtype: parameter dtype
    :param feature_scaling: 'raw' or 'pi' (module docstring)
    :param generator: random source of the initialisation (actor first, then critic)
    :param compile: run the PyTorch circuit simulator through ``torch.compile`` where it
        runs (circuits with ``method='blocks'`` or ``'halves'``, or where the C kernel cannot
        be built); ignored by the kernel and by MLPs
    :param circuit_actor_output: 'linear' or 'tanh' (module docstring); circuits only
    :param circuit_layer0: 'entangled' or 'rotations' (module docstring); circuits only
    :param circuit_encoding: 'xyz', 'x', 'y' or 'z' (module docstring); circuits only
    :param circuit_options: for circuits, passed to :class:`ReuploadingCircuit`
        (``method``, ``block_size``, ``use_light_cone``)
    :return: (actor, critic); ``actor(obs)`` -> (B, action_dim) actions,
        ``critic(obs, action)`` -> (B, 1)
    :raises ConfigError: for a bad name, bounds or option
    """
    spec = parse_model_name(name)
    if not action_high > action_low:
        raise ConfigError(f'action bounds: need low < high, got [{action_low}, {action_high}]')
    if obs_dim < 1 or action_dim < 1:
        raise ConfigError(f'obs_dim and action_dim must be >= 1, got {obs_dim}, {action_dim}')
    actor_scaling, critic_scaling = _scalings(feature_scaling, obs_dim, action_dim, dtype)
    check_circuit_choices({'circuit_actor_output': circuit_actor_output,
                           'circuit_layer0': circuit_layer0,
                           'circuit_encoding': circuit_encoding})
    bounds = {'action_low': action_low, 'action_high': action_high}
    common = {'dtype': dtype, 'generator': generator, 'model_name': name, **bounds}
    if spec.family == 'classical':
        if circuit_options:
            raise ConfigError(f'model {name!r}: circuit options {sorted(circuit_options)} do '
                              f'not apply to a classical model')
        actor = ClassicalActor(obs_dim, action_dim, spec.hidden, input_scaling=actor_scaling,
                               **common)
        critic = ClassicalCritic(obs_dim, action_dim, spec.hidden,
                                 input_scaling=critic_scaling, **common)
        return actor, critic
    if {'layer0', 'encoding'} & circuit_options.keys():
        raise ConfigError('give the circuit options layer0 and encoding as circuit_layer0 and '
                          'circuit_encoding')
    circuit_options.update(compile=compile, layer0=circuit_layer0, encoding=circuit_encoding)
    if spec.qubits < action_dim:
        raise ConfigError(f'model {name!r}: the actor measures {action_dim} qubits, '
                          f'it has {spec.qubits}')
    if spec.family == 'hybrid':
        sizes = {'obs_dim': obs_dim, 'action_dim': action_dim, 'output_init': OUTPUT_INIT}
        actor = hybrid_actor(spec.qubits, spec.layers, input_scaling=actor_scaling, **sizes,
                             output=circuit_actor_output, **common, **circuit_options)
        critic = hybrid_critic(spec.qubits, spec.layers, input_scaling=critic_scaling,
                               **sizes, **common, **circuit_options)
        return actor, critic
    actor_circuit = ReuploadingCircuit(spec.qubits, spec.layers, obs_dim,
                                       tuple(range(action_dim)), dtype=dtype,
                                       generator=generator, **circuit_options)
    critic_circuit = ReuploadingCircuit(spec.qubits, spec.layers, obs_dim + action_dim, (0,),
                                        dtype=dtype, generator=generator, **circuit_options)
    actor = QuantumActor(actor_circuit, input_scaling=actor_scaling, output_init=OUTPUT_INIT,
                         output=circuit_actor_output, model_name=name, **bounds)
    critic = QuantumCritic(critic_circuit, action_dim=action_dim, input_scaling=critic_scaling,
                           output_init=OUTPUT_INIT, model_name=name, **bounds)
    return actor, critic


def count_weights(module: nn.Module) -> int:
    """
    Count a module's trainable weights.

    :param module: any module
    :return: the sum of ``numel`` over parameters that require gradients
    """
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


def weight_counts(name: str) -> dict:
    """
    Weights of a named architecture, counted on the built modules.

    :param name: model name
    :return: ``{'name', 'actor', 'critic', 'total'}``
    """
    actor, critic = build_actor_critic(name, generator=torch.Generator().manual_seed(0))
    counts = {'name': name, 'actor': count_weights(actor), 'critic': count_weights(critic)}
    counts['total'] = counts['actor'] + counts['critic']
    return counts


def markdown_table(rows: list[dict]) -> str:
    """
    Format weight counts as a Markdown table.

    :param rows: dicts from :func:`weight_counts`
    :return: the table, one line per model
    """
    lines = ['| model | family | actor | critic | total |', '|---|---|---:|---:|---:|']
    for row in rows:
        family = parse_model_name(row['name']).family
        lines.append(f"| {row['name']} | {family} | {row['actor']} | {row['critic']} | "
                     f"{row['total']} |")
    return '\n'.join(lines)


def _models_command(args: argparse.Namespace) -> int:
    names = args.names or list(PAPER_MODELS)
    if args.hardware:
        return _hardware_command(names, args)
    rows = [weight_counts(name) for name in names]
    print(json.dumps(rows) if args.json else markdown_table(rows))
    return 0


def _hardware_command(names: list[str], args: argparse.Namespace) -> int:
    from qrl_nav.models.hardware_cost import cost_table, hardware_cost

    specs = [parse_model_name(name) for name in names]
    costs = [hardware_cost(spec.name, spec.qubits, spec.layers, shots=args.shots,
                           shot_rate=args.shot_rate)
             for spec in specs if spec.family != 'classical']
    if not costs:
        raise ConfigError(f'--hardware: no circuit model among {names}')
    if args.json:
        print(json.dumps([{**vars(cost), 'episode_s': cost.seconds(cost.episode_executions),
                           'update_s': cost.seconds(cost.update_executions),
                           'run_s': cost.seconds(cost.run_executions)} for cost in costs]))
    else:
        print(cost_table(costs))
    return 0


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """
    Register ``qrl-nav models [NAME...] [--json]``.

    :param subparsers: the ``qrl-nav`` subparsers
    """
    parser = subparsers.add_parser(
        'models', help='list architectures and their weight counts',
        description='Weight counts of actor and critic per architecture (paper, Table 1). '
                    f'Name patterns: {", ".join(NAME_PATTERNS)}.')
    parser.add_argument('names', nargs='*', metavar='NAME',
                        help='model names (default: the 13 of the paper)')
    parser.add_argument('--json', action='store_true', help='print JSON instead of Markdown')
    parser.add_argument('--hardware', action='store_true',
                        help='circuit models: device executions, shots and time per evaluation '
                             'episode, DDPG update (parameter shift, batch 64) and 120k run')
    parser.add_argument('--shots', type=int, default=1024,
                        help='with --hardware: shots per circuit execution (default 1024)')
    parser.add_argument('--shot-rate', type=float, default=4000.0,
                        help='with --hardware: device shots per second (default 4000)')
    parser.set_defaults(func=_models_command)
