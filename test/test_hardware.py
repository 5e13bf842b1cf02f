# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Finite shots and exact noise (``qrl_nav.models.sampled``, ``qrl_nav.models.noisy``).

- The gate list, simulated without noise, gives the C kernel's ``<Z>`` (1e-10, float64).
- Shot estimates: mean, variance and the joint covariance of the two measured qubits
  within bounds derived from N and the number of repetitions (seeded).
- Each noise channel, and all together, against PennyLane's ``default.mixed`` written out
  gate by gate here (channels from PennyLane's own classes, the two-qubit depolarizing
  channel from its 16 Pauli Kraus operators), on q_4_3 and on a 2-qubit circuit, to 1e-10.
- Bad input: an unknown channel, a strength outside [0, 1], shots < 1, a classical policy.
"""

import itertools
import math

import numpy as np
import pytest
import torch

from qrl_nav.cli import main
from qrl_nav.errors import ConfigError
from qrl_nav.learner.hardware import hardware_actor
from qrl_nav.models.noisy import NoiseModel, outcome_distribution, parse_noise
from qrl_nav.models.sampled import SampledCircuit, expectations_from_counts, sampled_actor
from qrl_nav.models.zoo import build_actor_critic

F64 = torch.float64
TOLERANCE = 1e-10


def actor_of(name: str, layer0: str = 'entangled', seed: int = 3) -> torch.nn.Module:
    actor, _ = build_actor_critic(name, dtype=F64, circuit_layer0=layer0,
                                  generator=torch.Generator().manual_seed(seed))
    return actor


def observations(count: int, seed: int = 4) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    obs = torch.rand(count, 6, dtype=F64, generator=generator)
    obs[:, 3] = (obs[:, 3] * 2 - 1) * math.pi
    return obs


@pytest.mark.parametrize('name,layer0', [('q_4_3', 'entangled'), ('q_8_5', 'entangled'),
                                         ('q_8_5', 'rotations'), ('q_2_2', 'entangled')])
def test_noiseless_gate_list_matches_the_kernel(name: str, layer0: str) -> None:
    circuit = actor_of(name, layer0).circuit
    obs = observations(3)
    exact = circuit(obs).detach().numpy()
    mine = np.stack([expectations_from_counts(outcome_distribution(circuit, row))
                     for row in obs.numpy()])
    np.testing.assert_allclose(mine, exact, atol=TOLERANCE, rtol=0)


def test_shot_estimates_have_the_binomial_mean_variance_and_covariance() -> None:
    """M repetitions of N shots: every statistic within 5 standard errors."""
    circuit = actor_of('q_4_3', seed=8).circuit
    obs = observations(1, seed=11)  # correlation coefficient of Z_0, Z_1: 0.60
    shots, repeats = 64, 4000
    sampled = SampledCircuit(circuit, shots=shots, seed=11)
    estimates = sampled(obs.expand(repeats, 6)).numpy()  # (M, 2)
    exact = circuit(obs).detach().numpy()[0]  # the kernel's <Z_0>, <Z_1>
    probabilities = outcome_distribution(circuit, obs.numpy()[0])
    zz = probabilities @ np.array([1.0, -1.0, -1.0, 1.0])  # <Z_0 Z_1>
    variance = (1 - exact ** 2) / shots  # of one N-shot estimate
    np.testing.assert_array_less(np.abs(estimates.mean(0) - exact),
                                 5 * np.sqrt(variance / repeats))
    # the sample variance of M values has standard error ~ sqrt(2 / (M - 1)) var (normal)
    np.testing.assert_array_less(np.abs(estimates.var(0, ddof=1) - variance),
                                 5 * np.sqrt(2 / (repeats - 1)) * variance)
    covariance = (zz - exact[0] * exact[1]) / shots  # joint sampling, not two draws
    scale = math.sqrt(variance[0] * variance[1] / repeats)
    assert abs(np.cov(estimates.T)[0, 1] - covariance) < 5 * scale
    assert abs(covariance) > 5 * scale, 'pick an input where the qubits are correlated'
    # every estimate is a multiple of 2 / N in [-1, 1]
    assert np.allclose(np.round(estimates * shots / 2), estimates * shots / 2)


def test_shot_sampling_is_seeded() -> None:
    actor = actor_of('q_4_3')
    obs = observations(5)
    first = sampled_actor(actor, shots=16, seed=1)(obs)
    again = sampled_actor(actor, shots=16, seed=1)(obs)
    other = sampled_actor(actor, shots=16, seed=2)(obs)
    assert torch.equal(first, again)
    assert not torch.equal(first, other)
    assert torch.equal(sampled_actor(actor)(obs), actor(obs))  # no shots, no noise: exact


# ---- noise channels against PennyLane default.mixed -----------------------------------

PAULI_MATRICES = [np.eye(2), np.array([[0, 1], [1, 0]]), np.array([[0, -1j], [1j, 0]]),
                  np.diag([1, -1])]


def two_qubit_depolarizing_kraus(probability: float) -> list[np.ndarray]:
    """sqrt(1 - p) I, sqrt(p / 15) P for the 15 non-identity two-qubit Paulis."""
    products = [np.kron(a, b) for a, b in itertools.product(PAULI_MATRICES, repeat=2)]
    return ([math.sqrt(1 - probability) * products[0].astype(complex)]
            + [math.sqrt(probability / 15) * product for product in products[1:]])


def pennylane_probabilities(qml, circuit, features: np.ndarray, noise: NoiseModel
                            ) -> np.ndarray:
    """Outcome distribution of the measured wires, the circuit and its channels by hand."""
    q = circuit.n_qubits
    initial = circuit.initial_weights.detach().numpy()
    weights = circuit.weights.detach().numpy()
    lambdas = circuit.lambdas.detach().numpy()
    gates = {'X': qml.RX, 'Y': qml.RY, 'Z': qml.RZ}
    kraus_2q = two_qubit_depolarizing_kraus(noise.depolarizing_2q)

    def decay(wire: int) -> None:
        qml.AmplitudeDamping(noise.amplitude_damping, wires=wire)
        qml.PhaseDamping(noise.phase_damping, wires=wire)

    def rotation(axis: str, angle: float, wire: int) -> None:
        gates[axis](angle, wires=wire)
        qml.DepolarizingChannel(noise.depolarizing_1q, wires=wire)
        decay(wire)

    def ring() -> None:
        for wire in range(q):
            pair = [wire, (wire + 1) % q]
            qml.CZ(wires=pair)
            qml.QubitChannel(kraus_2q, wires=pair)
            decay(pair[0])
            decay(pair[1])

    # readout error as BitFlip before measuring: default.mixed's readout_prob fails in
    # PennyLane 0.45 (it passes the float where its measurement expects channels)
    device = qml.device('default.mixed', wires=q)

    @qml.qnode(device)
    def run():
        for wire in range(q):
            for index, axis in enumerate('XYZ'):
                rotation(axis, initial[wire, index], wire)
        if circuit.layer0 == 'entangled':
            ring()
        for layer in range(circuit.n_layers):
            for wire in range(q):
                for k in range(len(features)):
                    rotation(circuit.encoding_axes[k],
                             lambdas[layer, wire, k] * features[(wire + k) % len(features)],
                             wire)
            for wire in range(q):
                for index, axis in enumerate('XYZ'):
                    rotation(axis, weights[layer, wire, index], wire)
            ring()
        for wire in circuit.measured:
            qml.BitFlip(noise.readout, wires=wire)
        return qml.probs(wires=list(circuit.measured))

    return np.asarray(run(), dtype=np.float64)


NOISE_CASES = {
    'depolarizing_2q': 'depolarizing:0.05/0',
    'depolarizing_1q': 'depolarizing:0/0.03',
    'amplitude_damping': 'amplitude_damping:0.04',
    'phase_damping': 'phase_damping:0.06',
    'readout': 'readout:0.1',
    'all': 'depolarizing:0.02,amplitude_damping:0.01,phase_damping:0.02,readout:0.03',
}


@pytest.fixture(scope='module')
def qml():
    return pytest.importorskip('pennylane')


@pytest.mark.parametrize('name', ['q_4_3', 'q_2_2'])
@pytest.mark.parametrize('case', sorted(NOISE_CASES))
def test_noise_channels_match_pennylane_default_mixed(qml, name: str, case: str) -> None:
    circuit = actor_of(name).circuit
    noise = parse_noise(NOISE_CASES[case])
    features = observations(1, seed=21).numpy()[0]
    expected = pennylane_probabilities(qml, circuit, features, noise)
    mine = outcome_distribution(circuit, features, noise)
    np.testing.assert_allclose(mine, expected, atol=TOLERANCE, rtol=0)
    noiseless = outcome_distribution(circuit, features)
    assert np.abs(mine - noiseless).max() > 1e-4, 'the channel must change the outcome'


def test_depolarizing_alone_sets_the_one_qubit_rate_to_a_tenth() -> None:
    noise = parse_noise('depolarizing:0.001,readout:0.02')
    assert (noise.depolarizing_2q, noise.depolarizing_1q, noise.readout) == (0.001, 1e-4, 0.02)
    assert parse_noise('depolarizing:1e-2/1e-4').depolarizing_1q == 1e-4


# ---- bad input -----------------------------------------------------------------------

@pytest.mark.parametrize('text,message', [
    ('bitflip:0.1', "unknown channel 'bitflip'"),
    ('depolarizing:1.5', 'outside [0, 1]'),
    ('readout:-0.1', 'outside [0, 1]'),
    ('phase_damping:nan', 'outside [0, 1]'),
    ('depolarizing:0.01/2', 'outside [0, 1]'),
    ('amplitude_damping', 'needs a strength'),
    ('readout:abc', 'not a number'),
    ('readout:0.1,readout:0.2', 'given twice'),
])
def test_bad_noise_is_refused_by_name(text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace('[', r'\[').replace(']', r'\]')):
        parse_noise(text)


@pytest.mark.parametrize('shots', [0, -3])
def test_shots_below_one_are_refused(shots: int) -> None:
    with pytest.raises(ConfigError, match='--shots must be an integer >= 1'):
        hardware_actor(actor_of('q_4_3'), seed=0, shots=shots)


def test_noise_and_backend_exclude_each_other() -> None:
    with pytest.raises(ConfigError, match='--noise and --backend exclude each other'):
        hardware_actor(actor_of('q_4_3'), seed=0, noise='readout:0.1', backend='fake_torino')


def test_classical_policy_with_shots_is_refused(capsys) -> None:
    assert main(['evaluate', '--policy', 'c_256_256_3x3', '--shots', '64',
                 '--episodes', '1']) == 2
    error = capsys.readouterr().err
    assert '--shots applies to circuit actors' in error and 'c_256_256 is classical' in error


def test_evaluate_with_shots_and_noise_runs_a_shipped_policy(capsys) -> None:
    assert main(['evaluate', '--policy', 'q_8_5_3x3', '--episodes', '1', '--shots', '256',
                 '--noise', 'depolarizing:0.001', '--json']) == 0
    result = __import__('json').loads(capsys.readouterr().out)
    assert (result['shots'], result['noise'], result['episodes']) == (256, 'depolarizing:0.001', 1)
    assert result['successes'] in (0, 1)


def test_the_project_works_without_qiskit() -> None:
    """With every Qiskit package unimportable: commands load, shots and noise work."""
    import subprocess
    import sys

    script = """
import sys
for name in ('qiskit', 'qiskit_aer', 'qiskit_ibm_runtime'):
    sys.modules[name] = None  # import raises ImportError
import torch
from qrl_nav.cli import build_parser
from qrl_nav.errors import ConfigError
from qrl_nav.learner.hardware import export_actor, hardware_actor
from qrl_nav.models.zoo import build_actor_critic
build_parser()
actor, _ = build_actor_critic('q_4_3')
hardware_actor(actor, seed=0, shots=8, noise='readout:0.1')(torch.zeros(1, 6))
try:
    export_actor('q_8_5_3x3', 'qasm3', sys.argv[1])
except ConfigError as error:
    print(error)
"""
    done = subprocess.run([sys.executable, '-c', script, '/nonexistent/out'],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "this needs Qiskit: pip install -e '.[hardware]'" in done.stdout


# ---- hardware cost -------------------------------------------------------------------

def test_shifted_angles_are_the_circuit_weights_and_the_schedule_is_the_learners() -> None:
    from qrl_nav.learner.config import TrainConfig
    from qrl_nav.learner.ddpg import DDPGConfig
    from qrl_nav.models.hardware_cost import PAPER_SCHEDULE, hardware_cost
    from qrl_nav.models.zoo import count_weights

    for name, qubits, layers in (('q_4_3', 4, 3), ('q_8_5', 8, 5)):
        actor, critic = build_actor_critic(name)
        cost = hardware_cost(name, qubits, layers)
        assert cost.actor_angles == count_weights(actor) - 2  # less the output weights
        assert cost.critic_angles == count_weights(critic) - 1
    config, ddpg = TrainConfig(), DDPGConfig()
    assert PAPER_SCHEDULE == {'batch_size': ddpg.batch_size, 'steps': config.steps,
                              'learning_starts': ddpg.learning_starts,
                              'policy_frequency': ddpg.policy_frequency,
                              'max_episode_steps': config.max_episode_steps}


def test_q_8_5_cost_by_hand(capsys) -> None:
    from qrl_nav.models.hardware_cost import hardware_cost

    cost = hardware_cost('q_8_5', 8, 5, shots=1000, shot_rate=2000)
    critic_update = 64 * (2 + 1 + 2 * 464)  # targets, Q, shifts of 464 angles
    actor_update = 64 * (1 + 2 * 384 + 1 + 2 * 8 * 5 * 2)  # mu, shifts, Q, dQ/da shifts
    assert cost.update_executions == critic_update + actor_update == 119_104
    assert cost.run_executions == 115_000 * critic_update + 57_500 * actor_update + 115_000
    assert cost.episode_executions == 100
    assert cost.seconds(cost.episode_executions) == 100 * 1000 / 2000
    assert main(['models', 'q_8_5', 'c_7_7', '--hardware']) == 0
    out = capsys.readouterr().out
    assert '| q_8_5 | 384 / 464 | 100, 1.02e+05, 26 s | 119,104,' in out and 'c_7_7' not in out
    assert main(['models', 'c_7_7', '--hardware']) == 2
