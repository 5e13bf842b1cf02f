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
from torch.optim.optimizer import _get_scalar_dtype

from qrl_nav.errors import ConfigError, check_keys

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
        if self.actor_loss_clip is None:
            self.actor_loss_clip = 'clip' if self.clip_actions else 'none'
        if self.actor_loss_clip not in ACTOR_LOSS_CLIPS:
            raise ConfigError(f'ddpg.actor_loss_clip: {self.actor_loss_clip!r} is not one of '
                              f'{list(ACTOR_LOSS_CLIPS)}')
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
    soft_update_params(list(target.parameters()), list(source.parameters()), tau)


def soft_update_params(targets: list[torch.Tensor], sources: list[torch.Tensor],
                       tau: float) -> None:
    """:func:`soft_update` on parameter lists (the learner keeps its lists)."""
    if len(targets) != len(sources):
        raise ValueError(f'soft_update: {len(targets)} target weights, {len(sources)} source')
    with torch.no_grad():
        # target + tau (source - target): one fused call for all weights
        torch._foreach_lerp_(targets, sources, tau)


def clear_grads(params: Iterable[torch.Tensor]) -> None:
    """Drop every gradient (``zero_grad(set_to_none=True)`` without the optimiser's hooks)."""
    for param in params:
        param.grad = None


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


class Adam(torch.optim.Adam):
    """
    ``torch.optim.Adam`` with its per-step bookkeeping trimmed, for networks of a few tensors.

    With the options DDPG uses (no weight decay, amsgrad, maximize, capturable, foreach or
    fused) ``step`` runs the arithmetic of torch's single-tensor Adam, operation for
    operation, so results and ``state_dict`` are torch's to the bit (tested); it skips the
    optimiser hooks and the profiler and dispatch layers, which cost more than the maths
    for a circuit's few hundred weights. Other options go to torch's own ``step``.
    """

    _PLAIN = {'amsgrad': False, 'weight_decay': 0, 'maximize': False, 'capturable': False,
              'differentiable': False, 'foreach': None, 'fused': None}

    @torch.no_grad()
    def step(self, closure=None):  # noqa: ANN001, ANN201 (torch's signature)
        """Take one Adam step (see the class docstring)."""
        if closure is not None or any(group.get(key) != value for group in self.param_groups
                                      for key, value in self._PLAIN.items()):
            return super().step(closure)
        for group in self.param_groups:
            beta1, beta2 = group['betas']
            lr, eps = group['lr'], group['eps']
            for param in group['params']:
                grad = param.grad
                if grad is None:
                    continue
                state = self.state[param]
                if not state:
                    state['step'] = torch.tensor(0.0, dtype=_get_scalar_dtype())
                    state['exp_avg'] = torch.zeros_like(param,
                                                        memory_format=torch.preserve_format)
                    state['exp_avg_sq'] = torch.zeros_like(param,
                                                           memory_format=torch.preserve_format)
                exp_avg, exp_avg_sq, step_t = state['exp_avg'], state['exp_avg_sq'], state['step']
                step_t += 1
                exp_avg.lerp_(grad, 1 - beta1)
                exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
                step = step_t.item()
                step_size = lr / (1 - beta1 ** step)
                bias_correction2_sqrt = (1 - beta2 ** step) ** 0.5
                denom = (exp_avg_sq.sqrt() / bias_correction2_sqrt).add_(eps)
                param.addcdiv_(exp_avg, denom, value=-step_size)
        return None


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


class DDPG:
    """The four networks, two optimisers and the update rule of DDPG."""

    def __init__(self, actor: nn.Module, critic: nn.Module, config: DDPGConfig) -> None:
        self.config = config
        self.actor = actor
        self.qf1 = critic
        self.actor_target = copy.deepcopy(actor)
        self.qf1_target = copy.deepcopy(critic)
        # not fused=True: the fused kernel rounds a tensor's tail unlike its body, so stacked
        # networks would drift from single ones
        self.actor_optimizer = Adam(_param_groups(actor, config))
        self.q_optimizer = Adam(_param_groups(critic, config))
        # parameter lists once: walking the modules costs more than a circuit's maths
        self._params = {name: list(getattr(self, name).parameters())
                        for name in ('actor', 'qf1', 'actor_target', 'qf1_target')}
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
        obs, actions = batch['obs'], batch['actions']
        rewards, next_obs, dones = batch['rewards'], batch['next_obs'], batch['dones']
        with torch.no_grad():
            next_state_actions = self._judged(self.actor_target(next_obs))
            qf1_next_target = self.qf1_target(next_obs, next_state_actions)
            # (..., batch) -> (..., batch, 1) so the sum broadcasts against the critic's output
            next_q_value = (rewards.unsqueeze(-1)
                            + (1.0 - dones.unsqueeze(-1)) * self.config.gamma * qf1_next_target)
        qf1_a_values = self.qf1(obs, actions)
        # each network's mean squared error, () or (N,): F.mse_loss to the bit for one network
        qf1_losses = ((qf1_a_values - next_q_value) ** 2).mean(dim=(-2, -1))
        clear_grads(self._params['qf1'])
        qf1_losses.sum().backward()
        self.q_optimizer.step()
        self.updates += 1
        # tolist(): a float for one network, a list of N floats for a stack
        metrics = {'losses/qf1_loss': qf1_losses.tolist(),
                   'losses/qf1_values': qf1_a_values.detach().mean(dim=(-2, -1)).tolist()}
        if self.updates % self.config.policy_frequency == 0:
            action, bounds = self.actor(obs), self.bounds()
            judged = actor_loss_action(action, *bounds, self.config.actor_loss_clip)
            actor_losses = -self.qf1(obs, judged).mean(dim=(-2, -1))
            metrics.update(out_of_bounds(action, *bounds))  # before the step moves them
            clear_grads(self._params['actor'])
            actor_losses.sum().backward()
            self.actor_optimizer.step()
            for name in ('actor', 'qf1'):
                soft_update_params(self._params[f'{name}_target'], self._params[name],
                                   self.config.tau)
            metrics['losses/actor_loss'] = actor_losses.tolist()
        return metrics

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
        # Adam's load_state_dict keeps tensors of the right dtype by reference: copy them so
        # two learners never share moment estimates.
        self.actor_optimizer.load_state_dict(copy.deepcopy(state['actor_optimizer']))
        self.q_optimizer.load_state_dict(copy.deepcopy(state['q_optimizer']))
        self.updates = int(state['updates'])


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
