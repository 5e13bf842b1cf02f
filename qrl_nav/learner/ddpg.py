# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""DDPG with CleanRL's `ddpg_continuous_action.py` semantics, importable and free of I/O.

The learner owns the four networks (actor, critic and their targets) and both Adam
optimisers; `DDPG.update(batch)` is one gradient step of the critic and, every
`policy_frequency` calls, one of the actor plus the soft target updates. The CLI's
in-process training loop and `trainer_node` both call the same `update`.
"""

from collections.abc import Iterable
import copy
from dataclasses import asdict, dataclass, fields

import torch
from torch import nn

from qrl_nav.errors import ConfigError, check_field_types, check_keys, check_range
from qrl_nav.learner.optim import Adam, FlatWeights, soft_update_flat

__all__ = ['Adam', 'DDPG', 'DDPGConfig', 'flat_parameters', 'load_flat_parameters',
           'soft_update']

NOISE_UNITS = ('wheel', 'action_scale')
# What the actor loss -Q(s, a) feeds the critic for the actor's raw action a (see
# actor_loss_action); docs/results/clip_study/ measures them.
ACTOR_LOSS_CLIPS = ('clip', 'straight_through', 'invert', 'none')


@dataclass
class DDPGConfig:
    """Hyperparameters; defaults are the paper's settings (section 4)."""

    gamma: float = 0.99  # discount factor
    tau: float = 0.005  # target smoothing coefficient (soft update)
    batch_size: int = 64  # transitions per gradient step
    buffer_size: int = 20_000  # replay buffer capacity
    learning_starts: int = 5_000  # uniform random actions before this step, no updates
    learning_rate: float = 1e-3  # Adam, circuit and NN weights
    output_learning_rate: float = 1e-2  # Adam, circuit output scaling weights
    exploration_noise: float = 1.0  # std of the Gaussian added to the actor's action
    noise_units: str = 'wheel'  # 'wheel': std in rad/s; 'action_scale': std x action_scale
    policy_frequency: int = 2  # actor and target updates every n-th critic update
    # Clip the actor's actions to the wheel bounds where the critic judges them (TD target,
    # and the actor loss unless actor_loss_clip says otherwise), as the robot executes
    # them; the paper is silent, and CleanRL's tanh
    # actor never leaves them. A no-op for tanh actors (c_*). A circuit actor's w * <Z>
    # leaves [-1, 1] once |w| > 1; unclipped, the critic extrapolates there and q_8_5 and
    # h_4_5 on 3x3 collapsed after learning (docs/results/).
    clip_actions: bool = True
    # The actor loss's treatment of an action outside the bounds (ACTOR_LOSS_CLIPS, see
    # actor_loss_action); unset, it follows clip_actions ('clip' or 'none'), so configs
    # and checkpoints from before it keep their meaning.
    actor_loss_clip: str | None = None

    def __post_init__(self) -> None:
        """Check every field's type, range and choices (errors name the key)."""
        if self.actor_loss_clip is None:
            self.actor_loss_clip = 'clip' if self.clip_actions else 'none'
        if self.actor_loss_clip not in ACTOR_LOSS_CLIPS:
            raise ConfigError(f'ddpg.actor_loss_clip: {self.actor_loss_clip!r} is not one of '
                              f'{list(ACTOR_LOSS_CLIPS)}')
        check_field_types(self, 'ddpg.')
        for name in ('learning_rate', 'output_learning_rate'):
            check_range(f'ddpg.{name}', getattr(self, name), 0.0, low_open=True)
        if self.noise_units not in NOISE_UNITS:
            raise ConfigError(
                f'ddpg.noise_units: {self.noise_units!r} is not one of {list(NOISE_UNITS)}')
        for name in ('gamma', 'tau'):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ConfigError(f'ddpg.{name}: {value} is outside [0, 1]')
        for name in ('batch_size', 'buffer_size', 'policy_frequency'):
            if getattr(self, name) < 1:
                raise ConfigError(f'ddpg.{name}: must be >= 1, got {getattr(self, name)}')
        if self.learning_starts < 0 or self.exploration_noise < 0:
            raise ConfigError('ddpg.learning_starts and ddpg.exploration_noise must be >= 0')

    @classmethod
    def from_dict(cls, values: dict) -> 'DDPGConfig':
        """Build from a mapping, naming any unknown key and the allowed ones."""
        check_keys(values, [f.name for f in fields(cls)], 'ddpg: ')
        return cls(**values)

    def to_dict(self) -> dict:
        return asdict(self)


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """Polyak averaging: target <- tau * source + (1 - tau) * target, in place."""
    with torch.no_grad():
        # target + tau (source - target): one fused call for all weights
        torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)


class _InvertGradients(torch.autograd.Function):
    """Clamp forward; backward, Hausknecht & Stone's (2016) inverting gradients."""

    @staticmethod
    def forward(ctx, action, low, high):  # noqa: ANN001, ANN205 (autograd's signature)
        ctx.save_for_backward(action, low, high)
        return torch.clamp(action, low, high)

    @staticmethod
    def backward(ctx, grad):  # noqa: ANN001, ANN205
        action, low, high = ctx.saved_tensors
        # grad is d(-Q)/da: negative where the critic asks for a larger action
        room = torch.where(grad < 0, high - action, action - low) / (high - low)
        return grad * room, None, None


def actor_loss_action(action: torch.Tensor, low: torch.Tensor, high: torch.Tensor,
                      mode: str) -> torch.Tensor:
    """
    Return the action the actor loss asks the critic about, for the actor's raw action.

    - 'clip': clamp(a); no gradient reaches a component outside [low, high].
    - 'straight_through': clamp(a) forward, identity backward: the critic's slope at the
      bound reaches a, so a critic that prefers the inside pulls it back in.
    - 'invert': clamp(a) forward; backward the gradient dQ/da times (high - a) / (high -
      low) where it asks for a larger action, (a - low) / (high - low) where smaller
      (Hausknecht & Stone 2016): it fades towards a bound and turns round beyond one.
    - 'none': a itself; the critic extrapolates outside the bounds.

    :param action: raw actor output, (..., action_dim)
    :param low: lower bounds, broadcastable to action
    :param high: upper bounds, broadcastable to action
    :param mode: one of :data:`ACTOR_LOSS_CLIPS`
    :return: the action for -Q(s, .), of action's shape
    """
    if mode == 'none':
        return action
    if mode == 'clip':
        return torch.clamp(action, low, high)
    if mode == 'straight_through':
        return action + (torch.clamp(action, low, high) - action).detach()
    if mode == 'invert':
        return _InvertGradients.apply(action, low.expand_as(action), high.expand_as(action))
    raise ConfigError(f'actor_loss_clip: {mode!r} is not one of {list(ACTOR_LOSS_CLIPS)}')


def out_of_bounds(action: torch.Tensor, low: torch.Tensor,
                  high: torch.Tensor) -> dict[str, list[float] | float]:
    """
    How far a batch of actions leaves the bounds, per network.

    :param action: (B, action_dim), or (N, B, action_dim) for stacked networks
    :return: ``charts/actor_out_of_bounds``: fraction of components outside [low, high];
        ``charts/actor_overshoot``: mean distance outside them over all components (0
        inside), in action units; floats, or lists of N floats
    """
    with torch.no_grad():
        overshoot = (action - torch.clamp(action, low, high)).abs()
        outside = (overshoot > 0).float()
        return {'charts/actor_out_of_bounds': outside.mean(dim=(-2, -1)).tolist(),
                'charts/actor_overshoot': overshoot.mean(dim=(-2, -1)).tolist()}


def _param_groups(module: nn.Module, config: DDPGConfig) -> list[dict]:
    """Adam groups: output scaling weights at `output_learning_rate`, the rest at the base."""
    groups = module.parameter_groups()
    result = [{'params': list(groups['body']), 'lr': config.learning_rate}]
    if groups.get('output'):
        result.append({'params': list(groups['output']), 'lr': config.output_learning_rate})
    counted = sum(p.numel() for group in result for p in group['params'])
    total = sum(p.numel() for p in module.parameters())
    if counted != total:
        raise ValueError(f'parameter_groups() of {type(module).__name__} covers {counted} of '
                         f'{total} weights')
    return result


_MEAN_GRADIENTS: dict = {}


def _mean_gradient(values: torch.Tensor) -> float:
    """Return what autograd's MeanBackward0 gives each entry of a batch mean: 1 / count."""
    key = (values.shape[-2] * values.shape[-1], values.dtype)
    if key not in _MEAN_GRADIENTS:  # the division in the values' dtype, as autograd's
        _MEAN_GRADIENTS[key] = float(torch.ones((), dtype=key[1]) / key[0])
    return _MEAN_GRADIENTS[key]


class DDPG:
    """
    The four networks, two optimisers and the update rule of DDPG.

    Each network's weights are views of one flat buffer
    (:class:`qrl_nav.learner.optim.FlatWeights`), so an Adam step is one C kernel call per
    parameter group and the soft updates one ``lerp_``. Networks with ``forward_cached`` and
    ``backward_cached`` (MLPs; circuits and hybrids on the C kernel) are updated without
    autograd, by their own backward pass of autograd's operations; others, and the
    'invert' actor loss, by autograd, their gradients copied into the flat buffer in one
    call. Either way the weights after an update are CleanRL's lines' to the bit
    (test/test_ddpg.py).
    """

    def __init__(self, actor: nn.Module, critic: nn.Module, config: DDPGConfig) -> None:
        self.config = config
        self.actor = actor
        self.qf1 = critic
        self.actor_target = copy.deepcopy(actor)
        self.qf1_target = copy.deepcopy(critic)
        groups = {name: _param_groups(getattr(self, name), config)
                  for name in ('actor', 'qf1', 'actor_target', 'qf1_target')}
        self.flat = {name: FlatWeights([group['params'] for group in module_groups])
                     for name, module_groups in groups.items()}
        # not torch's fused=True: it rounds a tensor's tail unlike its body, so stacked
        # networks would drift from single ones; this Adam is torch's single-tensor one
        self.actor_optimizer = Adam(groups['actor'], flat=self.flat['actor'])
        self.q_optimizer = Adam(groups['qf1'], flat=self.flat['qf1'])
        # Networks with a cached forward and backward (MLPs, circuits on the C kernel) skip
        # autograd; 'invert' keeps its autograd node.
        self.manual = (all(_runs_cached(module) for module in (actor, critic))
                       and config.actor_loss_clip != 'invert')
        self.updates = 0

    @property
    def noise_std(self) -> torch.Tensor:
        """Exploration noise std per action dimension, in wheel units (rad/s)."""
        scale = self.actor.action_scale
        if self.config.noise_units == 'wheel':
            return torch.full_like(scale, self.config.exploration_noise)
        return scale * self.config.exploration_noise

    def act(self, obs: torch.Tensor, generator: torch.Generator | None = None,
            explore: bool = True,
            generators: list[torch.Generator] | None = None) -> torch.Tensor:
        """
        Actor's action for a batch of observations, plus clipped Gaussian noise.

        :param obs: (B, obs_dim), or (N, B, obs_dim) for stacked networks
        :param generator: source of the exploration noise
        :param explore: add the noise
        :param generators: stacked networks: one noise source per network instead
        :return: actions of the obs' leading shape, within the bounds
        """
        with torch.no_grad():
            action = self.actor(obs)
            if explore:
                if generators is not None:
                    noise = torch.stack([torch.randn(action.shape[1:], generator=g,
                                                     dtype=action.dtype) for g in generators])
                else:
                    noise = torch.randn(action.shape, generator=generator, dtype=action.dtype)
                action = action + noise * self.noise_std
            return self.clip(action)

    def bounds(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Return the actor's action bounds, action_bias -+ action_scale."""
        return (self.actor.action_bias - self.actor.action_scale,
                self.actor.action_bias + self.actor.action_scale)

    def clip(self, action: torch.Tensor) -> torch.Tensor:
        """Clamp actions to the actor's bounds, action_bias +- action_scale."""
        return torch.clamp(action, *self.bounds())

    def _judged(self, action: torch.Tensor) -> torch.Tensor:
        """Return the action the TD target asks about: clipped if ``clip_actions`` is set."""
        return self.clip(action) if self.config.clip_actions else action

    def update(self, batch: dict[str, torch.Tensor]) -> dict:
        """
        One DDPG step on a batch (obs, actions, rewards, next_obs, dones).

        A batch with a leading network axis, obs (N, B, obs_dim), trains stacked networks
        (:mod:`qrl_nav.models.stacked`): each network's loss is its own batch mean and their
        sum is minimised, so every network gets exactly its own gradient.

        :return: metrics, floats; lists of N floats for stacked networks
        """
        if self.manual:
            with torch.no_grad():
                return self._update_manual(batch)
        return self._update_autograd(batch)

    def _next_q_value(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """Return the TD target r + (1 - done) gamma Q'(s', mu'(s')), (..., B, 1)."""
        rewards, next_obs, dones = batch['rewards'], batch['next_obs'], batch['dones']
        with torch.no_grad():
            next_state_actions = self._judged(self.actor_target(next_obs))
            qf1_next_target = self.qf1_target(next_obs, next_state_actions)
            # (..., batch) -> (..., batch, 1) so the sum broadcasts against the critic's output
            return (rewards.unsqueeze(-1)
                    + (1.0 - dones.unsqueeze(-1)) * self.config.gamma * qf1_next_target)

    def _step(self, name: str, loss: torch.Tensor, optimizer: Adam) -> None:
        """Autograd's gradient of ``loss`` for network ``name`` into its flat buffer; step."""
        grads = torch.autograd.grad(loss, self.flat[name].params)
        torch._foreach_copy_(self.flat[name].grad_views, grads)
        _optimizer_step(optimizer)

    def _soft_updates(self) -> None:
        soft_update_flat([self.flat['actor_target'], self.flat['qf1_target']],
                         [self.flat['actor'], self.flat['qf1']], self.config.tau)

    def _update_autograd(self, batch: dict[str, torch.Tensor]) -> dict:
        obs, actions = batch['obs'], batch['actions']
        next_q_value = self._next_q_value(batch)
        qf1_a_values = self.qf1(obs, actions)
        # each network's mean squared error, () or (N,): F.mse_loss to the bit for one network
        qf1_losses = ((qf1_a_values - next_q_value) ** 2).mean(dim=(-2, -1))
        self._step('qf1', qf1_losses.sum(), self.q_optimizer)
        self.updates += 1
        # tolist(): a float for one network, a list of N floats for a stack
        metrics = {'losses/qf1_loss': qf1_losses.tolist(),
                   'losses/qf1_values': qf1_a_values.detach().mean(dim=(-2, -1)).tolist()}
        if self.updates % self.config.policy_frequency == 0:
            action, bounds = self.actor(obs), self.bounds()
            judged = actor_loss_action(action, *bounds, self.config.actor_loss_clip)
            actor_losses = -self.qf1(obs, judged).mean(dim=(-2, -1))
            metrics.update(out_of_bounds(action, *bounds))  # before the step moves them
            # the actor's gradient only: the critic's weight gradients would be discarded
            self._step('actor', actor_losses.sum(), self.actor_optimizer)
            self._soft_updates()
            metrics['losses/actor_loss'] = actor_losses.tolist()
        return metrics

    def _update_manual(self, batch: dict[str, torch.Tensor]) -> dict:
        """
        :meth:`_update_autograd`'s arithmetic without autograd (MLPs, circuits on the kernel).

        The gradients are autograd's: of the mean squared error, ``(1 / count) * (2 diff)``
        (MeanBackward0, PowBackward0; both factors are exact scalings, so one product by
        ``2 / count`` rounds alike), of ``-mean(Q)``, ``-1 / count`` everywhere, of the clip
        to the bounds, the gradient where the action is within them and 0 elsewhere
        (ClampBackward1). A tanh actor's ``bias + scale * tanh`` never leaves [bias - scale,
        bias + scale] (rounding is monotonic and ``scale * 1`` exact), so for a ``bounded``
        actor the clip is an identity, and its backward too: both are skipped.
        """
        obs, actions = batch['obs'], batch['actions']
        rewards, next_obs, dones = batch['rewards'], batch['next_obs'], batch['dones']
        bounded = self.actor.bounded
        next_state_actions, _ = self.actor_target.forward_cached(next_obs)
        if not bounded:
            next_state_actions = self._judged(next_state_actions)
        qf1_next_target, _ = self.qf1_target.forward_cached(next_obs, next_state_actions)
        next_q_value = (rewards.unsqueeze(-1)
                        + (1.0 - dones.unsqueeze(-1)) * self.config.gamma * qf1_next_target)
        qf1_a_values, cache = self.qf1.forward_cached(obs, actions)
        diff = qf1_a_values - next_q_value
        qf1_losses = (diff ** 2).mean(dim=(-2, -1))
        grad_q = diff * (2.0 * _mean_gradient(diff))
        self.qf1.backward_cached(cache, grad_q, weights=True, action_grad=False)
        _optimizer_step(self.q_optimizer)
        self.updates += 1
        metrics = {'losses/qf1_loss': qf1_losses.tolist(),
                   'losses/qf1_values': qf1_a_values.mean(dim=(-2, -1)).tolist()}
        if self.updates % self.config.policy_frequency == 0:
            action, actor_cache = self.actor.forward_cached(obs)
            mode, bounds = self.config.actor_loss_clip, self.bounds()
            judged = action if bounded else actor_loss_action(action, *bounds, mode)
            q_pi, critic_cache = self.qf1.forward_cached(obs, judged)
            actor_losses = -q_pi.mean(dim=(-2, -1))
            grad_action = self.qf1.backward_cached(critic_cache, self._actor_loss_grad(q_pi),
                                                   weights=False, action_grad=True)
            if mode == 'clip' and not bounded:  # ClampBackward1: no gradient outside
                inside = (action >= bounds[0]).logical_and_(action <= bounds[1])
                grad_action = torch.where(inside, grad_action, 0.0)
            metrics.update(out_of_bounds(action, *bounds))  # 0 for a tanh actor
            self.actor.backward_cached(actor_cache, grad_action)
            _optimizer_step(self.actor_optimizer)
            self._soft_updates()
            metrics['losses/actor_loss'] = actor_losses.tolist()
        return metrics

    def _actor_loss_grad(self, q_pi: torch.Tensor) -> torch.Tensor:
        """Return autograd's gradient of ``-mean(Q)`` with respect to Q (kept: read only)."""
        cached = getattr(self, '_actor_grad', None)
        if cached is None or cached.shape != q_pi.shape or cached.dtype != q_pi.dtype:
            cached = self._actor_grad = torch.full_like(q_pi, -_mean_gradient(q_pi))
        return cached

    def state_dict(self) -> dict:
        """Everything needed to continue learning exactly: weights, targets, optimisers."""
        return {
            'actor': self.actor.state_dict(),
            'qf1': self.qf1.state_dict(),
            'actor_target': self.actor_target.state_dict(),
            'qf1_target': self.qf1_target.state_dict(),
            'actor_optimizer': self.actor_optimizer.state_dict(),
            'q_optimizer': self.q_optimizer.state_dict(),
            'updates': self.updates,
        }

    def load_state_dict(self, state: dict) -> None:
        self.actor.load_state_dict(state['actor'])
        self.qf1.load_state_dict(state['qf1'])
        self.actor_target.load_state_dict(state['actor_target'])
        self.qf1_target.load_state_dict(state['qf1_target'])
        # Adam copies the moments into its flat buffers: two learners never share them
        self.actor_optimizer.load_state_dict(state['actor_optimizer'])
        self.q_optimizer.load_state_dict(state['q_optimizer'])
        self.updates = int(state['updates'])


def _optimizer_step(optimizer: torch.optim.Optimizer) -> None:
    """Step: this package's Adam without torch's per-call wrapper, any other as it is."""
    step_flat = getattr(optimizer, 'step_flat', None)
    if step_flat is not None:
        step_flat()
    else:
        optimizer.step()


def _runs_cached(module: nn.Module) -> bool:
    """Return whether a network updates without autograd (``forward_cached`` runs here)."""
    if not hasattr(module, 'forward_cached'):
        return False
    runs_cached = getattr(module, 'runs_cached', None)
    return runs_cached is None or runs_cached()


def flat_parameters(module: nn.Module) -> torch.Tensor:
    """All weights of a module as one float32 vector (the `/policy_weights` payload)."""
    return torch.cat([p.detach().reshape(-1).float() for p in module.parameters()])


def load_flat_parameters(module: nn.Module, flat: Iterable[float]) -> None:
    """Copy a flat vector from `flat_parameters` back into a module of the same shape."""
    flat = torch.as_tensor(list(flat) if not torch.is_tensor(flat) else flat)
    expected = sum(p.numel() for p in module.parameters())
    if flat.numel() != expected:
        raise ValueError(f'expected {expected} weights for {getattr(module, "model_name", "?")},'
                         f' got {flat.numel()}')
    offset = 0
    with torch.no_grad():
        for param in module.parameters():
            count = param.numel()
            param.copy_(flat[offset:offset + count].view_as(param).to(param.dtype))
            offset += count
