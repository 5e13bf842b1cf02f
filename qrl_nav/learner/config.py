# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""The configuration of a training run, and the environment and learner it builds."""

from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import torch
import yaml

from qrl_nav.errors import ConfigError, check_field_types, check_keys, check_range
from qrl_nav.learner.checkpoint import model_options
from qrl_nav.learner.ddpg import DDPG, DDPGConfig
from qrl_nav.mdp.kinematics import ACTION_PERIOD_S, physics_steps
from qrl_nav.mdp.reward import REWARD_VARIANTS
from qrl_nav.models.circuit import ENCODING_CHOICES, LAYER0_CHOICES
from qrl_nav.models.heads import ACTOR_OUTPUTS as CIRCUIT_ACTOR_OUTPUTS
from qrl_nav.models.zoo import FEATURE_SCALINGS, parse_model_name

MAX_SEED = 2 ** 62
"""Seeds go to numpy (>= 0) and torch (int64, after adding small offsets)."""


@dataclass
class TrainConfig:
    """One training run; every choice the paper leaves open is a named field."""

    model: str = 'q_8_5'  # zoo name: q_<qubits>_<layers>, h_<qubits>_<layers>, c_<h1>_<h2>
    maze: str = '3x3'  # maze name or YAML path
    seed: int = 1  # seeds torch, numpy and the environment
    steps: int = 120_000  # total environment steps (the paper's budget)
    checkpoint_every: int = 10_000  # steps between checkpoints (taken at episode ends)
    feature_scaling: str = 'raw'  # circuit input: 'raw' features or rescaled to [-pi, pi]
    circuit_actor_output: str = 'linear'  # circuit actor: 'linear' w<Z> or 'tanh' tanh(w<Z>)
    circuit_layer0: str = 'entangled'  # layer 0: RX RY RZ + CZ ring (paper) or 'rotations'
    circuit_encoding: str = 'xyz'  # encoding axes by position: X, Y, Z, X, ... or 'x', 'y', 'z'
    reward_variant: str = 'progress'  # see qrl_nav.mdp.reward.RewardConfig
    max_episode_steps: int = 100  # truncation
    # Bullet's time step (s), 50 of them an action; 0.02 (25) halves the physics' cost and
    # keeps the calibration (docs/benchmarks.md), but the sweep's runs were made at 0.01
    physics_dt_s: float = 0.01
    eval_episodes: int = 10  # deterministic test episodes at the end
    eval_start_noise_m: float = 0.05  # start position noise of test episodes (uniform, m)
    eval_start_noise_yaw_rad: float = 0.05  # start yaw noise of test episodes (uniform, rad)
    eval_seed: int = 1000  # seed of the test episodes' start noise
    # steps at the run's end whose actors (one per 1,000 steps) are averaged into
    # policy_tail.pt and tested beside the final actor; 0: none. Training is unchanged.
    tail_average_steps: int = 20_000
    threads: int = 1  # torch threads (1 on shared machines: 2 threads can be 300x slower)
    # torch.compile the PyTorch circuit simulator, which runs only where the C kernel cannot
    # be built (no C compiler); the kernel itself needs no warm-up
    compile: bool = False
    ddpg: DDPGConfig = field(default_factory=DDPGConfig)

    def __post_init__(self) -> None:
        """Check every field's type, range and choices (errors name the key)."""
        if isinstance(self.ddpg, dict):
            self.ddpg = DDPGConfig.from_dict(self.ddpg)
        if not isinstance(self.ddpg, DDPGConfig):
            raise ConfigError(f'ddpg: {self.ddpg!r:.80} is not a mapping of DDPG settings')
        check_field_types(self)
        for key, choices in (('circuit_actor_output', CIRCUIT_ACTOR_OUTPUTS),
                             ('circuit_layer0', LAYER0_CHOICES),
                             ('circuit_encoding', ENCODING_CHOICES),
                             ('feature_scaling', FEATURE_SCALINGS),
                             ('reward_variant', REWARD_VARIANTS)):
            if getattr(self, key) not in choices:
                raise ConfigError(f'{key}: {getattr(self, key)!r} is not one of {list(choices)}')
        for key, low in (('steps', 1), ('checkpoint_every', 1), ('max_episode_steps', 1),
                         ('eval_episodes', 1), ('threads', 1), ('tail_average_steps', 0),
                         ('seed', 0), ('eval_seed', 0),
                         ('eval_start_noise_m', 0.0), ('eval_start_noise_yaw_rad', 0.0)):
            check_range(key, getattr(self, key), low, MAX_SEED if 'seed' in key else None)
        _check_physics_dt(self.physics_dt_s)
        if not self.maze:
            raise ConfigError("maze: '' is empty; give a maze name (3x3, 4x4, 5x5) or a YAML path")
        parse_model_name(self.model)

    @classmethod
    def from_dict(cls, values: dict) -> 'TrainConfig':
        """Build from a mapping, naming any unknown key and the allowed ones."""
        check_keys(values, [f.name for f in fields(cls)], 'config: ')
        return cls(**values)

    @classmethod
    def from_yaml(cls, path: str | Path) -> 'TrainConfig':
        """
        Read a config file (``qrl-nav train --config``, a run's ``config.yaml``).

        :raises ConfigError: naming the file, and the key and allowed values where one is
            unknown, of the wrong type or out of range
        """
        try:
            values = yaml.safe_load(Path(path).read_text()) or {}
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
            raise ConfigError(f'{path}: cannot read config ({error})') from None
        if not isinstance(values, dict):
            raise ConfigError(f'{path}: expected a mapping of config keys')
        try:
            return cls.from_dict(values)
        except ConfigError as error:
            raise ConfigError(f'{path}: {error}') from None
        except TypeError as error:  # a key given twice or a non-string key
            raise ConfigError(f'{path}: {error}') from None

    def to_dict(self) -> dict:
        return asdict(self)


def _check_physics_dt(physics_dt_s: float) -> None:
    """Raise ConfigError unless an action (0.5 s) is a whole number of physics steps."""
    try:
        physics_steps(ACTION_PERIOD_S, physics_dt_s)
    except ValueError as error:
        raise ConfigError(f'physics_dt_s: {error}') from None


def make_env(config: TrainConfig, evaluation: bool = False):
    """Build the environment of a run (evaluation adds the seeded start-pose noise)."""
    from qrl_nav.mdp.reward import RewardConfig
    from sim_node.env import MazeEnv

    noise_m = config.eval_start_noise_m if evaluation else 0.0
    noise_yaw = config.eval_start_noise_yaw_rad if evaluation else 0.0
    return MazeEnv(config.maze, max_steps=config.max_episode_steps,
                   reward=RewardConfig(variant=config.reward_variant),
                   start_noise_m=noise_m, start_noise_yaw_rad=noise_yaw,
                   physics_dt_s=config.physics_dt_s)


def build_learner(config: TrainConfig) -> DDPG:
    """Build the run's actor and critic from its seed and model options, and their DDPG."""
    from qrl_nav.models.zoo import build_actor_critic

    generator = torch.Generator().manual_seed(config.seed)
    actor, critic = build_actor_critic(config.model, **model_options(config.to_dict()),
                                       generator=generator, compile=config.compile)
    return DDPG(actor, critic, config.ddpg)
