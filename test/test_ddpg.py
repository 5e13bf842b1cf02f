# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""DDPG update rule, soft target updates and configuration errors."""

import numpy as np
import pytest
import torch

from qrl_nav.errors import ConfigError
from qrl_nav.learner.ddpg import (
    DDPG,
    DDPGConfig,
    flat_parameters,
    load_flat_parameters,
    soft_update,
)
from qrl_nav.models.zoo import build_actor_critic

ACTION_LOW, ACTION_HIGH = 0.0, 10.0
"""The wheel speed bounds (rad/s) of the zoo's default actors."""


def fixed_batch(size: int = 64, seed: int = 0) -> dict[str, torch.Tensor]:
    rng = np.random.default_rng(seed)
    obs = rng.uniform(0, 1, (size, 6)).astype(np.float32)
    return {'obs': torch.as_tensor(obs),
            'actions': torch.as_tensor(rng.uniform(0, 10, (size, 2)).astype(np.float32)),
            'rewards': torch.as_tensor(rng.normal(0, 1, size).astype(np.float32)),
            'next_obs': torch.as_tensor(rng.uniform(0, 1, (size, 6)).astype(np.float32)),
            'dones': torch.as_tensor((rng.uniform(0, 1, size) < 0.1).astype(np.float32))}


def learner(model: str = 'c_16_16', **config) -> DDPG:
    actor, critic = build_actor_critic(model, generator=torch.Generator().manual_seed(0))
    return DDPG(actor, critic, DDPGConfig(**config))


def test_soft_update_is_polyak_average():
    source, target = torch.nn.Linear(3, 2), torch.nn.Linear(3, 2)
    expected = [0.005 * s.detach() + 0.995 * t.detach()
                for s, t in zip(source.parameters(), target.parameters())]
    soft_update(target, source, tau=0.005)
    for param, want in zip(target.parameters(), expected):
        torch.testing.assert_close(param.detach(), want, rtol=0, atol=1e-7)


def test_soft_update_tau_one_copies():
    source, target = torch.nn.Linear(3, 2), torch.nn.Linear(3, 2)
    soft_update(target, source, tau=1.0)
    for param, want in zip(target.parameters(), source.parameters()):
        assert torch.equal(param, want)


@pytest.mark.parametrize('model', ['c_16_16', 'q_4_3', 'h_4_3'])
def test_updates_lower_critic_loss_on_a_fixed_batch(model):
    torch.manual_seed(0)
    ddpg = learner(model, tau=0.0)  # frozen targets: a fixed regression problem
    batch = fixed_batch()
    first = ddpg.update(batch)['losses/qf1_loss']
    for _ in range(150):
        last = ddpg.update(batch)['losses/qf1_loss']
    assert last < 0.8 * first


@pytest.mark.parametrize('model, config, manual', [
    ('c_16_16', {}, True), ('q_4_3', {}, True),  # the path without autograd
    ('c_16_16', {'actor_loss_clip': 'invert'}, False), ('q_4_3', {'method': 'blocks'}, False)])
def test_actor_and_targets_update_every_policy_frequency(model, config, manual):
    config = dict(config)  # the parameter dict is pytest's, shared by every run in a process
    options = {'method': config.pop('method')} if 'method' in config else {}
    actor, critic = build_actor_critic(model, generator=torch.Generator().manual_seed(0),
                                       **options)
    ddpg = DDPG(actor, critic, DDPGConfig(policy_frequency=2, **config))
    assert ddpg.manual is manual
    batch = fixed_batch()
    target_before = flat_parameters(ddpg.actor_target).clone()
    actor_before = flat_parameters(ddpg.actor).clone()
    metrics = ddpg.update(batch)
    assert 'losses/actor_loss' not in metrics
    assert torch.equal(flat_parameters(ddpg.actor), actor_before)
    assert torch.equal(flat_parameters(ddpg.actor_target), target_before)
    metrics = ddpg.update(batch)
    assert 'losses/actor_loss' in metrics
    assert not torch.equal(flat_parameters(ddpg.actor), actor_before)
    assert not torch.equal(flat_parameters(ddpg.actor_target), target_before)
    assert ddpg.updates == 2 and ddpg.state_dict()['updates'] == 2
    actor_after = flat_parameters(ddpg.actor).clone()
    assert 'losses/actor_loss' not in ddpg.update(batch)  # the third: critic only
    assert torch.equal(flat_parameters(ddpg.actor), actor_after)


def test_output_weights_get_their_own_learning_rate():
    ddpg = learner('q_4_3')
    rates = sorted(group['lr'] for group in ddpg.actor_optimizer.param_groups)
    assert rates == [1e-3, 1e-2]
    output = {id(p) for p in ddpg.actor.parameter_groups()['output']}
    group = next(g for g in ddpg.actor_optimizer.param_groups if g['lr'] == 1e-2)
    assert {id(p) for p in group['params']} == output
    other = learner('q_4_3', learning_rate=5e-4, output_learning_rate=2e-2)
    for optimizer in (other.actor_optimizer, other.q_optimizer):
        assert sorted(group['lr'] for group in optimizer.param_groups) == [5e-4, 2e-2]
    classical = learner('c_7_7', learning_rate=5e-4)
    assert [group['lr'] for group in classical.actor_optimizer.param_groups] == [5e-4]


class UngroupedCritic(torch.nn.Module):
    """A critic whose parameter_groups() forgets one of its weights."""

    def __init__(self) -> None:
        super().__init__()
        self.body, self.forgotten = torch.nn.Linear(8, 1), torch.nn.Parameter(torch.zeros(3))

    def parameter_groups(self) -> dict:
        return {'body': list(self.body.parameters())}


def test_parameter_groups_must_cover_every_weight():
    actor, _ = build_actor_critic('c_7_7')
    with pytest.raises(ValueError, match=r'^parameter_groups\(\) of UngroupedCritic covers 9 of '
                                         r'12 weights$'):
        DDPG(actor, UngroupedCritic(), DDPGConfig())


@pytest.mark.parametrize('model, clip, manual', [
    ('c_7_7', 'clip', True), ('c_7_7', 'none', True), ('c_7_7', 'straight_through', True),
    ('c_7_7', 'invert', False), ('q_4_3', 'clip', True), ('h_4_3', 'none', True),
    ('q_4_3', 'invert', False)])
def test_networks_skip_autograd_unless_inverting(model, clip, manual):
    assert learner(model, actor_loss_clip=clip).manual is manual


class ForeignCircuit(torch.nn.Module):
    """A circuit module of someone else's (as the bench's PennyLane one): no on_kernel."""

    def __init__(self, circuit: torch.nn.Module) -> None:
        super().__init__()
        self.inner = circuit
        self.lambdas, self.measured = circuit.lambdas, circuit.measured

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.inner(x)


def test_circuits_off_the_kernel_update_by_autograd():
    actor, critic = build_actor_critic('q_4_3', generator=torch.Generator().manual_seed(0),
                                       method='blocks')
    assert not DDPG(actor, critic, DDPGConfig()).manual
    actor, critic = build_actor_critic('q_4_3', generator=torch.Generator().manual_seed(0))
    actor.circuit = ForeignCircuit(actor.circuit)
    ddpg = DDPG(actor, critic, DDPGConfig(policy_frequency=1))
    assert not ddpg.manual
    assert 'losses/actor_loss' in ddpg.update(fixed_batch())


@pytest.mark.parametrize('model, options, config', [
    ('q_4_3', {}, {'actor_loss_clip': 'clip'}),
    ('q_4_3', {'output_weight': 4.0}, {'actor_loss_clip': 'clip'}),
    ('q_4_3', {'output_weight': 4.0}, {'actor_loss_clip': 'straight_through'}),
    ('q_4_3', {'output_weight': 4.0}, {'clip_actions': False}),
    ('q_4_3', {'circuit_actor_output': 'tanh', 'feature_scaling': 'pi'}, {}),
    ('h_4_3', {'output_weight': 4.0}, {}),
    ('h_4_3', {'feature_scaling': 'pi'}, {'actor_loss_clip': 'straight_through'}),
    ('q_8_5', {'circuit_layer0': 'rotations'}, {}),
    ('q_4_3', {'on_the_bounds': True}, {'actor_loss_clip': 'clip'})])
def test_circuit_update_without_autograd_is_autograds_to_the_bit(model, options, config):
    """Four updates of the cached forward and backward against the autograd path."""
    options = dict(options)
    output_weight = options.pop('output_weight', None)
    on_the_bounds = options.pop('on_the_bounds', False)
    learners = []
    for manual in (True, False):
        actor, critic = build_actor_critic(model, generator=torch.Generator().manual_seed(3),
                                           **options)
        with torch.no_grad():
            if output_weight is not None:  # w <Z> leaves the bounds: the clip acts
                actor.output_weights.fill_(output_weight)
            if on_the_bounds:  # no rotation: <Z> = 1, the actions exactly 10 and 0, where
                for param in actor.circuit.parameters():  # the clip's gradient still flows
                    param.zero_()
                actor.output_weights.copy_(torch.tensor([1.0, -1.0]))
                actions = actor(fixed_batch()['obs'])
                assert (actions[:, 0] == 10.0).all() and (actions[:, 1] == 0.0).all()
        ddpg = DDPG(actor, critic, DDPGConfig(policy_frequency=1, **config))
        assert ddpg.manual
        ddpg.manual = manual
        learners.append(ddpg)
    for step in range(4):
        batch = fixed_batch(size=(64, 48, 64, 64)[step], seed=step)
        ours, theirs = (ddpg.update(batch) for ddpg in learners)
        assert ours == theirs, step
    for name in ('actor', 'qf1', 'actor_target', 'qf1_target'):
        for key, value in getattr(learners[1], name).state_dict().items():
            assert torch.equal(getattr(learners[0], name).state_dict()[key], value), (name, key)
    for key in ('actor_optimizer', 'q_optimizer'):
        theirs = getattr(learners[1], key).state_dict()['state']
        for index, moments in getattr(learners[0], key).state_dict()['state'].items():
            for name, value in moments.items():
                assert torch.equal(value, theirs[index][name]), (key, index, name)


def test_mean_gradient_is_one_over_the_count_in_the_values_dtype(monkeypatch):
    from qrl_nav.learner import ddpg as ddpg_module
    from qrl_nav.learner.ddpg import _mean_gradient

    monkeypatch.setattr(ddpg_module, '_MEAN_GRADIENTS', {})  # every call below computes
    assert _mean_gradient(torch.zeros(7, 1, dtype=torch.float64)) == 1 / 7
    assert _mean_gradient(torch.zeros(2, 3, 5)) == float(torch.tensor(1 / 15, dtype=torch.float32))
    assert _mean_gradient(torch.zeros(2, 3, 5)) != 1 / 15  # rounded to float32


def test_exploration_noise_std_and_clipping():
    ddpg = learner(exploration_noise=1.0)
    with torch.no_grad():  # a zero last layer: the actor's action is the bounds' centre, 5
        ddpg.actor.net[-1].weight.zero_()
        ddpg.actor.net[-1].bias.zero_()
    obs = torch.rand(4000, 6)
    deterministic = ddpg.act(obs, explore=False)
    assert torch.equal(deterministic, torch.full((4000, 2), 5.0))
    noise = ddpg.act(obs, torch.Generator().manual_seed(0)) - deterministic
    # 8000 draws 5 std from either bound: none clipped; the sample std is 1 +- 0.008
    assert noise.std().item() == pytest.approx(1.0, abs=0.04)
    assert noise.mean().item() == pytest.approx(0.0, abs=0.04)
    wide = learner(exploration_noise=20.0)
    noisy = wide.act(obs, torch.Generator().manual_seed(0))
    assert noisy.min().item() == 0.0 and noisy.max().item() == 10.0  # clipped to the bounds
    assert ((noisy > 0.0) & (noisy < 10.0)).any()
    scaled = learner(noise_units='action_scale', exploration_noise=0.2)
    assert torch.allclose(scaled.noise_std, torch.full((2,), 1.0))


def centred(ddpg: DDPG) -> DDPG:
    """Zero the classical actor's last layer: every action is the bounds' centre, 5."""
    with torch.no_grad():
        ddpg.actor.net[-1].weight.zero_()
        ddpg.actor.net[-1].bias.zero_()
    return ddpg


@pytest.mark.parametrize('dtype', [torch.float32, torch.float64])
def test_exploration_noise_is_the_generators_draw_times_the_std(dtype):
    actor, critic = build_actor_critic('c_7_7', dtype=dtype)
    ddpg = centred(DDPG(actor, critic, DDPGConfig(exploration_noise=0.5)))
    obs = torch.rand(5, 6, dtype=dtype)
    noisy = ddpg.act(obs, torch.Generator().manual_seed(7))
    draw = torch.randn((5, 2), generator=torch.Generator().manual_seed(7), dtype=dtype)
    assert noisy.dtype == dtype
    assert torch.equal(noisy, 5.0 + draw * 0.5)


@pytest.mark.parametrize('dtype', [torch.float32, torch.float64])
def test_stacked_exploration_draws_each_networks_noise_from_its_generator(dtype):
    from qrl_nav.models.stacked import stack_actors, stack_critics

    singles = [centred(DDPG(*build_actor_critic('c_7_7', dtype=dtype), DDPGConfig()))
               for _ in range(3)]
    stacked = DDPG(stack_actors([s.actor for s in singles]),
                   stack_critics([s.qf1 for s in singles]), DDPGConfig(exploration_noise=0.5))
    obs = torch.rand(3, 4, 6, dtype=dtype)
    generators = [torch.Generator().manual_seed(seed) for seed in (1, 2, 3)]
    noisy = stacked.act(obs, generators=generators)
    assert noisy.dtype == dtype
    for index, seed in enumerate((1, 2, 3)):
        draw = torch.randn((4, 2), generator=torch.Generator().manual_seed(seed), dtype=dtype)
        assert torch.equal(noisy[index], 5.0 + draw * 0.5), index


@pytest.mark.parametrize('actor_loss_clip', ['clip', 'invert'])  # manual and autograd path
def test_stacked_update_is_each_networks_own(actor_loss_clip):
    """Two c_7_7 learners updated as one stack: the same weights and metrics, to the bit."""
    import copy

    from qrl_nav.models.stacked import network_state, stack_actors, stack_critics

    config = DDPGConfig(policy_frequency=1, actor_loss_clip=actor_loss_clip)
    singles = [DDPG(*build_actor_critic('c_7_7', generator=torch.Generator().manual_seed(seed)),
                    config) for seed in (1, 2)]
    stacked = DDPG(stack_actors([copy.deepcopy(s.actor) for s in singles]),
                   stack_critics([copy.deepcopy(s.qf1) for s in singles]), config)
    for step in range(2):
        batches = [fixed_batch(seed=10 * step + index) for index in range(2)]
        single_metrics = [s.update(b) for s, b in zip(singles, batches, strict=True)]
        metrics = stacked.update({k: torch.stack([b[k] for b in batches]) for k in batches[0]})
        for name in ('losses/qf1_loss', 'losses/qf1_values', 'losses/actor_loss'):
            assert metrics[name] == [m[name] for m in single_metrics], name
    for index, single in enumerate(singles):
        for name in ('actor', 'qf1', 'actor_target', 'qf1_target'):
            got = network_state(getattr(stacked, name), index, getattr(single, name))
            for key, value in getattr(single, name).state_dict().items():
                assert torch.equal(got[key], value), (index, name, key)


class RecordingCritic(torch.nn.Module):
    """Wraps a critic and keeps every action it is asked about."""

    def __init__(self, critic: torch.nn.Module) -> None:
        super().__init__()
        self.critic = critic
        self.seen = []

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        self.seen.append(action.detach().clone())
        return self.critic(obs, action)

    def parameter_groups(self) -> dict:
        return self.critic.parameter_groups()


@pytest.mark.parametrize('clip_actions', [False, True])
def test_clip_actions_bounds_what_the_critic_judges(clip_actions):
    actor, critic = build_actor_critic('q_4_3', generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        actor.output_weights.fill_(4.0)  # w <Z> now leaves [-1, 1] for most observations
    ddpg = DDPG(actor, RecordingCritic(critic), DDPGConfig(policy_frequency=1,
                                                           clip_actions=clip_actions))
    ddpg.qf1_target.seen, ddpg.qf1.seen = [], []
    ddpg.update(fixed_batch())
    target_actions = ddpg.qf1_target.seen[0]
    replayed, actor_loss_actions = ddpg.qf1.seen
    for judged in (target_actions, actor_loss_actions):
        assert bool(((judged >= 0) & (judged <= 10)).all()) == clip_actions
    torch.testing.assert_close(replayed, fixed_batch()['actions'])  # data is never clipped


def test_config_errors_name_the_key():
    with pytest.raises(ConfigError, match='noise_units'):
        DDPGConfig(noise_units='furlongs')
    with pytest.raises(ConfigError, match=r"^ddpg: unknown key\(s\) \['gama'\]"):
        DDPGConfig.from_dict({'gama': 0.9})
    with pytest.raises(ConfigError, match='tau'):
        DDPGConfig(tau=1.5)
    with pytest.raises(ConfigError, match=r"^ddpg\.gamma: '0\.9' is a string"):
        DDPGConfig(gamma='0.9')
    for name in ('learning_rate', 'output_learning_rate'):
        with pytest.raises(ConfigError, match=rf'^ddpg\.{name}: 0\.0 is outside \(0\.0, inf\)$'):
            DDPGConfig(**{name: 0.0})
        assert getattr(DDPGConfig(**{name: 1e-9}), name) == 1e-9
    with pytest.raises(ConfigError, match='^ddpg.batch_size: must be >= 1, got 0$'):
        DDPGConfig(batch_size=0)
    message = '^ddpg.learning_starts and ddpg.exploration_noise must be >= 0$'
    for bad in ({'learning_starts': -1}, {'exploration_noise': -0.1}):
        with pytest.raises(ConfigError, match=message):
            DDPGConfig(**bad)
    edge = DDPGConfig(learning_starts=0, exploration_noise=0.0)  # no warm-up, no noise
    assert (edge.learning_starts, edge.exploration_noise) == (0, 0.0)


def test_config_round_trips_through_a_dict():
    config = DDPGConfig(tau=0.01, actor_loss_clip='invert')
    values = config.to_dict()
    assert values['tau'] == 0.01 and values['actor_loss_clip'] == 'invert'
    assert values['gamma'] == 0.99 and len(values) == 12
    assert DDPGConfig.from_dict(values) == config


def test_state_dict_round_trip_continues_identically():
    first, second = learner(), learner()
    batch = fixed_batch()
    for _ in range(3):
        first.update(batch)
    second.load_state_dict(first.state_dict())
    assert first.update(batch) == second.update(batch)
    assert torch.equal(flat_parameters(first.actor), flat_parameters(second.actor))


def test_flat_parameters_round_trip_and_length_check():
    ddpg = learner('q_4_3')
    flat = flat_parameters(ddpg.actor)
    assert flat.numel() == 122
    other = learner('q_4_3').actor
    load_flat_parameters(other, flat.tolist())
    assert torch.equal(flat_parameters(other), flat)
    with pytest.raises(ValueError, match='^expected 122 weights for q_4_3, got 121$'):
        load_flat_parameters(other, flat[:-1])
    with pytest.raises(ValueError, match=r'^expected 3 weights for \?, got 2$'):
        load_flat_parameters(torch.nn.Linear(2, 1), [1.0, 2.0])


@pytest.mark.parametrize('flat', [False, True])
def test_ddpg_adam_is_torch_adam_to_the_bit(flat: bool) -> None:
    """The trimmed Adam takes torch's steps exactly and keeps torch's state_dict."""
    import copy

    from qrl_nav.learner.optim import Adam, FlatWeights

    torch.manual_seed(0)
    ours_params = [torch.nn.Parameter(torch.randn(shape)) for shape in ((5, 3), (7,), (1,))]
    theirs_params = [torch.nn.Parameter(p.detach().clone()) for p in ours_params]

    def groups(params: list) -> list[dict]:
        return [{'params': params[:2], 'lr': 1e-3}, {'params': params[2:], 'lr': 1e-2}]

    weights = FlatWeights([ours_params[:2], ours_params[2:]]) if flat else None
    ours, theirs = Adam(groups(ours_params), flat=weights), torch.optim.Adam(groups(theirs_params))
    for _ in range(25):
        for a, b in zip(ours_params, theirs_params, strict=True):
            b.grad = torch.randn_like(a) * 10.0 ** torch.randint(-6, 2, a.shape)
            if flat:
                a.grad.copy_(b.grad)  # the flat buffer's view
            else:
                a.grad = b.grad.clone()
        ours.step()
        theirs.step()
    for a, b in zip(ours_params, theirs_params, strict=True):
        assert torch.equal(a, b)
    mine, torch_state = ours.state_dict(), theirs.state_dict()
    assert mine['param_groups'] == torch_state['param_groups']
    for key, values in torch_state['state'].items():
        for name, value in values.items():
            assert torch.equal(mine['state'][key][name], value), (key, name)
    # a checkpoint of torch's Adam continues in ours exactly
    resumed = Adam(groups(ours_params), flat=weights)
    resumed.load_state_dict(copy.deepcopy(theirs.state_dict()))  # torch keeps references
    assert resumed.state_dict()['state'][0]['step'] == 25
    for a, b in zip(ours_params, theirs_params, strict=True):
        b.grad = torch.randn_like(a)
        a.grad.copy_(b.grad) if flat else setattr(a, 'grad', b.grad.clone())
    resumed.step()
    theirs.step()
    for a, b in zip(ours_params, theirs_params, strict=True):
        assert torch.equal(a, b)


def test_fused_adam_is_used_on_an_mkl_build() -> None:
    """Torch's CPU wheels are MKL builds: the C Adam must pass its self-check there."""
    from qrl_nav.learner import optim

    if 'mkl' not in torch.__config__.show().lower():
        pytest.skip('not an MKL build of torch: the flat torch operations run')
    assert optim.fused_adam() is not None, optim._STATE.get('reason')


def _torch_optimizers(learner: DDPG) -> None:
    """Give a learner torch's own Adams (fresh, as CleanRL builds them) over its groups."""
    for name in ('actor_optimizer', 'q_optimizer'):
        groups = [{'params': list(group['params']), 'lr': group['lr']}
                  for group in getattr(learner, name).param_groups]
        setattr(learner, name, torch.optim.Adam(groups))


def cleanrl_adam(network: torch.nn.Module) -> torch.optim.Adam:
    """CleanRL's ``optim.Adam``, with the paper's rate of 1e-2 for the output scaling weights."""
    named = dict(network.named_parameters())
    output = [named.pop('output_weights')] if 'output_weights' in named else []
    groups = [{'params': list(named.values()), 'lr': 1e-3}]
    return torch.optim.Adam(groups + ([{'params': output, 'lr': 1e-2}] if output else []))


@pytest.mark.parametrize('tau', [0.0, 1.0, 0.005])
@pytest.mark.parametrize('model,options', [('c_7_7', {}), ('q_4_3', {}), ('h_4_3', {}),
                                           ('c_16_16', {'feature_scaling': 'pi'}),
                                           ('q_4_3', {'circuit_actor_output': 'tanh',
                                                      'feature_scaling': 'pi'}),
                                           ('q_4_3', {'output_weight': 4.0})])
def test_update_is_cleanrl_update_to_the_bit(model: str, options: dict, tau: float) -> None:
    """
    Three updates against CleanRL's lines, written here without qrl_nav.learner.

    The reference is ``ddpg_continuous_action.py``'s training block (``F.mse_loss``,
    ``-qf1(obs, actor(obs)).mean()``, ``torch.optim.Adam``, its Polyak loop) on networks built
    from the same seed, with the paper's two learning rates and one deviation, the clip of
    the actor's actions to [0, 10] rad/s where the critic judges them (``clip_actions``, a
    no-op for tanh actors). At tau 0 and 1 CleanRL's ``tau * p + (1 - tau) * t`` is exact, as
    is our ``lerp_``, so all four networks match to the bit after three updates; at 0.005
    the two round unlike (lerp is one fused multiply-add), so one update is compared: the
    actor and critic to the bit, the targets to float32 rounding (later updates would
    carry that rounding through Adam's step, which amplifies it where a gradient is ~0).
    """
    import copy

    import torch.nn.functional as F  # noqa: N812

    gamma = 0.99

    options = dict(options)
    output_weight = options.pop('output_weight', None)

    def networks() -> tuple[torch.nn.Module, torch.nn.Module]:
        actor, critic = build_actor_critic(model, generator=torch.Generator().manual_seed(4),
                                           **options)
        if output_weight is not None:  # w <Z> leaves [-1, 1]: the clip to [0, 10] acts
            with torch.no_grad():
                actor.output_weights.fill_(output_weight)
        return actor, critic

    ddpg = DDPG(*networks(), DDPGConfig(policy_frequency=1, tau=tau, gamma=gamma))
    actor, qf1 = networks()
    target_actor, qf1_target = copy.deepcopy(actor), copy.deepcopy(qf1)
    q_optimizer, actor_optimizer = cleanrl_adam(qf1), cleanrl_adam(actor)
    exact = tau in (0.0, 1.0)
    for step in range(3 if exact else 1):
        data = fixed_batch(size=(64, 32, 64)[step], seed=step)  # a new batch size: new caches
        metrics = ddpg.update(data)
        with torch.no_grad():
            next_state_actions = target_actor(data['next_obs']).clamp(ACTION_LOW, ACTION_HIGH)
            qf1_next_target = qf1_target(data['next_obs'], next_state_actions)
            next_q_value = (data['rewards'].flatten() + (1 - data['dones'].flatten())
                            * gamma * (qf1_next_target).view(-1))
        qf1_a_values = qf1(data['obs'], data['actions']).view(-1)
        qf1_loss = F.mse_loss(qf1_a_values, next_q_value)
        q_optimizer.zero_grad()
        qf1_loss.backward()
        q_optimizer.step()
        actor_loss = -qf1(data['obs'],
                          actor(data['obs']).clamp(ACTION_LOW, ACTION_HIGH)).mean()
        actor_optimizer.zero_grad()
        actor_loss.backward()
        actor_optimizer.step()
        for param, target_param in zip(actor.parameters(), target_actor.parameters()):
            target_param.data.copy_(tau * param.data + (1 - tau) * target_param.data)
        for param, target_param in zip(qf1.parameters(), qf1_target.parameters()):
            target_param.data.copy_(tau * param.data + (1 - tau) * target_param.data)
        assert metrics['losses/qf1_loss'] == pytest.approx(qf1_loss.item(), rel=1e-6)
        assert metrics['losses/actor_loss'] == pytest.approx(actor_loss.item(), rel=1e-6)
        assert metrics['losses/qf1_values'] == pytest.approx(qf1_a_values.mean().item(),
                                                             rel=1e-6)
    pairs = {'actor': actor, 'qf1': qf1, 'actor_target': target_actor, 'qf1_target': qf1_target}
    for name, reference in pairs.items():
        for key, value in reference.state_dict().items():
            ours = getattr(ddpg, name).state_dict()[key]
            if exact or not name.endswith('_target'):
                assert torch.equal(ours, value), (name, key)
            else:
                torch.testing.assert_close(ours, value, rtol=1e-6, atol=1e-7, msg=(name, key))


@pytest.mark.parametrize('tau', [0.0, 1.0, 0.005])
def test_update_is_the_cleanrl_module_update(tau: float) -> None:
    """Against qrl_nav.bench.cleanrl, CleanRL's code itself with policy_frequency 2.

    CleanRL's Polyak line ``tau * p + (1 - tau) * t`` rounds unlike lerp_; at tau 0 and 1
    both are exact, so everything matches to the bit; at 0.005 the targets differ by
    rounding and the weights stay within float tolerance.
    """
    from qrl_nav.bench.cleanrl import Actor, CleanRLDDPG, QNetwork, load_classical

    actor, critic = build_actor_critic('c_16_16', generator=torch.Generator().manual_seed(2))
    bounds = {'action_low': 0.0, 'action_high': 10.0}
    theirs_actor, theirs_critic = Actor(6, 2, (16, 16), **bounds), QNetwork(6, 2, (16, 16),
                                                                             **bounds)
    load_classical(theirs_actor, actor)
    load_classical(theirs_critic, critic)
    ours = DDPG(actor, critic, DDPGConfig(policy_frequency=2, tau=tau))
    theirs = CleanRLDDPG(theirs_actor, theirs_critic, tau=tau, policy_frequency=2)
    for step in range(8):
        batch = fixed_batch(seed=step)
        # ours also logs the critic's mean Q, and how far actor updates leave the bounds
        charts = {'charts/actor_out_of_bounds', 'charts/actor_overshoot'} if step % 2 else set()
        assert ours.update(batch).keys() == (theirs.update(batch).keys()
                                             | {'losses/qf1_values'} | charts)
    pairs = [(ours.actor, theirs.actor), (ours.qf1, theirs.qf1),
             (ours.actor_target, theirs.target_actor), (ours.qf1_target, theirs.qf1_target)]
    for mine, other in pairs:
        for a, b in zip(mine.parameters(), other.parameters(), strict=True):
            if tau in (0.0, 1.0):
                assert torch.equal(a, b)
            else:
                torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize('model', ['q_4_3', 'c_7_7'])
def test_old_checkpoints_load_into_flat_buffers(model: str) -> None:
    """A learner state in torch's Adam layout (old runs) loads and continues exactly."""
    import copy

    old = learner(model)
    _torch_optimizers(old)  # per-tensor moments, as every checkpoint before flat buffers
    batch = fixed_batch()
    for _ in range(3):
        old.update(batch)
    new = learner(model)
    new.load_state_dict(copy.deepcopy(old.state_dict()))
    for _ in range(2):
        assert new.update(batch) == old.update(batch)
    for name in ('actor', 'qf1', 'actor_target', 'qf1_target'):
        assert torch.equal(flat_parameters(getattr(new, name)),
                           flat_parameters(getattr(old, name))), name
    saved = new.state_dict()['q_optimizer']
    for key, values in old.state_dict()['q_optimizer']['state'].items():
        for name, value in values.items():
            assert torch.equal(saved['state'][key][name], value), (key, name)
