# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Circuit and DDPG-update timings: this project's simulator against PennyLane, side by side.

For each model and backend (``qrl_nav``, the default simulation method: the fused C kernel;
``qrl_nav_torch``, the torch simulator 'blocks', through torch.compile unless uncompiled;
PennyLane ``default.qubit`` with backprop, ``lightning.qubit`` with the adjoint method) on
the same circuit, weights, batch and thread count, it times actor and critic
forward+backward at batch 64, action selection at batch 1 and one full DDPG update (critic
step, actor step, both Adams, soft updates of the two targets: ``policy_frequency=1`` so that
every update has all of them). Backends run interleaved, one measurement each per round, and
the report holds medians, so a noisy shared machine slows them alike. PennyLane is optional:
without it only this project's backends run.
"""

import contextlib
import gc
import math
import resource
import statistics
import time

import torch
from torch import nn

from qrl_nav.models import kernel
from qrl_nav.models.circuit import DEFAULT_METHOD, ReuploadingCircuit
from qrl_nav.models.zoo import build_actor_critic, parse_model_name

DEFAULT_MODELS = ('q_4_3', 'q_4_5', 'q_8_3', 'q_8_5', 'q_12_5', 'h_4_3', 'h_8_5', 'c_16_16',
                  'c_256_256')
QUICK_MODELS = ('q_8_5',)
BACKENDS = ('qrl_nav', 'qrl_nav_torch', 'default.qubit', 'lightning.qubit')
OWN_METHODS = {'qrl_nav': DEFAULT_METHOD, 'qrl_nav_torch': 'blocks'}
"""This project's backends and their simulation methods; torch.compile applies to
'qrl_nav_torch' only (the C kernel is compiled already)."""
PENNYLANE_DIFF_METHODS = {'default.qubit': 'backprop', 'lightning.qubit': 'adjoint'}
BATCH = 64
MEASUREMENTS = ('actor_fb_ms', 'critic_fb_ms', 'act_ms', 'update_ms')
REPEATS = {'qrl_nav': 20, 'qrl_nav_torch': 10, 'default.qubit': 5, 'lightning.qubit': 2}
QUICK_REPEATS = {'qrl_nav': 5, 'qrl_nav_torch': 3, 'default.qubit': 2, 'lightning.qubit': 1}
SCALING_QUBITS = (4, 6, 8, 10, 12, 14, 16)
SCALING_LAYERS = (3, 5)
_QNODES: dict = {}


def pennylane_available() -> bool:
    """Return whether PennyLane (a benchmark and test dependency only) is importable."""
    try:
        import pennylane  # noqa: F401
    except ImportError:
        return False
    return True


def _qnode(device_name: str, circuit: ReuploadingCircuit):
    """Build (once per shape) a PennyLane QNode of the circuit of :mod:`qrl_nav.models.circuit`."""
    key = (device_name, circuit.n_qubits, circuit.n_layers, circuit.n_features,
           circuit.measured, circuit.layer0, circuit.encoding)
    if key in _QNODES:
        return _QNODES[key]
    import pennylane as qml

    q, layers, f = circuit.n_qubits, circuit.n_layers, circuit.n_features
    rotations = {'X': qml.RX, 'Y': qml.RY, 'Z': qml.RZ}
    measured, axes = circuit.measured, circuit.encoding_axes

    @qml.qnode(qml.device(device_name, wires=q), interface='torch',
               diff_method=PENNYLANE_DIFF_METHODS[device_name])
    def run(inputs, initial_weights, weights, lambdas):
        for wire in range(q):
            qml.RX(initial_weights[wire, 0], wires=wire)
            qml.RY(initial_weights[wire, 1], wires=wire)
            qml.RZ(initial_weights[wire, 2], wires=wire)
        if circuit.layer0 == 'entangled':
            for wire in range(q):
                qml.CZ(wires=[wire, (wire + 1) % q])
        for layer in range(layers):
            for wire in range(q):
                for k in range(f):
                    rotations[axes[k]](
                        lambdas[layer, wire, k] * inputs[:, (wire + k) % f], wires=wire)
            for wire in range(q):
                qml.RX(weights[layer, wire, 0], wires=wire)
                qml.RY(weights[layer, wire, 1], wires=wire)
                qml.RZ(weights[layer, wire, 2], wires=wire)
            for wire in range(q):
                qml.CZ(wires=[wire, (wire + 1) % q])
        return [qml.expval(qml.PauliZ(wire)) for wire in measured]

    _QNODES[key] = run
    return run


class PennyLaneCircuit(nn.Module):
    """The same circuit and parameters as a :class:`ReuploadingCircuit`, run by PennyLane."""

    def __init__(self, circuit: ReuploadingCircuit, device_name: str) -> None:
        """
        Wrap a circuit; its parameters stay the trainable ones.

        :param circuit: the circuit whose weights PennyLane uses
        :param device_name: 'default.qubit' or 'lightning.qubit'
        """
        super().__init__()
        if device_name not in PENNYLANE_DIFF_METHODS:
            raise ValueError(f'device must be one of {sorted(PENNYLANE_DIFF_METHODS)}, '
                             f'got {device_name!r}')
        self.inner = circuit
        self.device_name = device_name
        self.measured = circuit.measured

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """
        Return <Z> of the measured qubits, computed by PennyLane.

        :param x: (B, f) input features
        :return: (B, len(measured))
        """
        inner = self.inner
        values = _qnode(self.device_name, inner)(x, inner.initial_weights, inner.weights,
                                                 inner.lambdas)
        values = [torch.as_tensor(value) for value in values]
        # one (B,) tensor per measured qubit -> (B, m); a batch of one may come back as ()
        return torch.stack([value.reshape(x.shape[0]) for value in values], dim=1).to(x.dtype)


def build_backend(name: str, backend: str, *, compile: bool,
                  seed: int = 0) -> tuple[nn.Module, nn.Module]:
    """
    Build actor and critic of a model for one backend, from the same seeded weights.

    :param name: model name
    :param backend: one of :data:`BACKENDS`
    :param compile: torch.compile the ``qrl_nav_torch`` circuits (the others ignore it)
    :param seed: initialisation seed (the same for every backend)
    :return: (actor, critic)
    """
    if backend not in BACKENDS:
        raise ValueError(f'backend must be one of {BACKENDS}, got {backend!r}')
    options = {}
    if parse_model_name(name).family != 'classical' and backend in OWN_METHODS:
        options['method'] = OWN_METHODS[backend]
        options['compile'] = compile and backend == 'qrl_nav_torch'
    actor, critic = build_actor_critic(name, generator=torch.Generator().manual_seed(seed),
                                       **options)
    if backend not in OWN_METHODS:
        actor.circuit = PennyLaneCircuit(actor.circuit, backend)
        critic.circuit = PennyLaneCircuit(critic.circuit, backend)
    return actor, critic


def random_batch(batch: int, seed: int = 1) -> dict[str, torch.Tensor]:
    """
    Draw a replay-like batch within the feature and action bounds.

    :param batch: batch size
    :param seed: random seed
    :return: obs, actions, rewards, next_obs, dones
    """
    generator = torch.Generator().manual_seed(seed)

    def observations() -> torch.Tensor:
        obs = torch.rand(batch, 6, generator=generator)
        obs[:, 3] = (obs[:, 3] * 2 - 1) * math.pi
        return obs

    return {'obs': observations(), 'actions': 10.0 * torch.rand(batch, 2, generator=generator),
            'rewards': torch.rand(batch, generator=generator), 'next_obs': observations(),
            'dones': torch.zeros(batch)}


class Subject:
    """One backend of one model: its learner and the timed operations."""

    def __init__(self, name: str, backend: str, batch: dict[str, torch.Tensor], *,
                 compile: bool, warm_up: bool = True) -> None:
        """
        Build the networks and learner, then warm up (compilation happens here).

        :param name: model name
        :param backend: one of :data:`BACKENDS`
        :param batch: the batch every measurement uses
        :param compile: torch.compile the ``qrl_nav_torch`` circuits
        :param warm_up: run every operation once before timing (else only action selection)
        """
        from qrl_nav.learner.ddpg import DDPG, DDPGConfig

        self.name, self.backend, self.batch = name, backend, batch
        actor, critic = build_backend(name, backend, compile=compile)
        self.learner = DDPG(actor, critic, DDPGConfig(policy_frequency=1))
        self.times: dict[str, list[float]] = {key: [] for key in MEASUREMENTS}
        rss_before = _peak_rss_mb()
        start = time.perf_counter()
        operations = self.operations()
        for operation in operations.values() if warm_up else [operations['act_ms']]:
            operation()
        self.warmup_s = time.perf_counter() - start
        self.rss_growth_mb = _peak_rss_mb() - rss_before

    def operations(self) -> dict:
        """Return the timed operations by measurement name."""
        learner, batch = self.learner, self.batch
        obs, actions = batch['obs'], batch['actions']

        def actor_fb() -> None:
            learner.actor(obs).sum().backward()

        def critic_fb() -> None:
            learner.qf1(obs, actions).sum().backward()

        def act() -> None:
            with torch.no_grad():
                learner.actor(obs[:1])

        def update() -> None:
            learner.update(batch)

        return {'actor_fb_ms': actor_fb, 'critic_fb_ms': critic_fb, 'act_ms': act,
                'update_ms': update}

    def measure_once(self) -> None:
        """Time every operation once."""
        for key, operation in self.operations().items():
            start = time.perf_counter()
            operation()
            self.times[key].append(1e3 * (time.perf_counter() - start))

    def back_to_back_update_ms(self, count: int = 30) -> float:
        """Return the median of ``count`` DDPG updates run one after the other (ms)."""
        times = []
        with no_gc():
            for _ in range(count):
                start = time.perf_counter()
                self.learner.update(self.batch)
                times.append(1e3 * (time.perf_counter() - start))
        return statistics.median(times)

    def medians(self) -> dict[str, float]:
        """Return the median of every measurement (ms)."""
        return {key: statistics.median(values) for key, values in self.times.items() if values}


@contextlib.contextmanager
def no_gc():
    """
    Time without garbage collection, as timeit does, after one collection.

    PennyLane leaves millions of objects for the collector to walk; a collection that falls
    inside one backend's timing would be charged to it.
    """
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


def _peak_rss_mb() -> float:
    """Peak resident memory of this process (MiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench_model(name: str, backends: tuple[str, ...], repeats: dict[str, int], *,
                compile: bool, warm_up_pennylane: bool = True, log=None) -> dict:
    """
    Benchmark one model on several backends, interleaved.

    :param name: model name
    :param backends: backends to run (PennyLane ones are skipped for classical models)
    :param repeats: measurements per backend
    :param compile: torch.compile the ``qrl_nav_torch`` circuits
    :param warm_up_pennylane: run every PennyLane operation once before timing
    :param log: callable for progress lines, or None
    :return: the model's result record: per measurement, milliseconds by backend;
        ``ratio_vs_default_qubit``, default.qubit's update time over ``qrl_nav``'s (None
        without default.qubit), and ``ratio_vs_default_qubit_by_backend`` for every other
        backend; ``kernel``, whether ``qrl_nav`` ran the C kernel (else it fell back to
        'blocks', uncompiled)
    """
    classical = parse_model_name(name).family == 'classical'
    if classical:
        backends = ('qrl_nav',)
    batch = random_batch(BATCH)
    subjects = []
    for backend in backends:
        if log:
            log(f'{name}: warming up {backend}')
        subjects.append(Subject(name, backend, batch, compile=compile,
                                warm_up=backend in OWN_METHODS or warm_up_pennylane))
    for round_index in range(max(repeats[backend] for backend in backends)):
        with no_gc():
            for subject in subjects:
                if round_index < repeats[subject.backend]:
                    subject.measure_once()
    back_to_back = {}
    for subject in subjects:
        if subject.backend in OWN_METHODS:
            back_to_back[subject.backend] = round(subject.back_to_back_update_ms(), 3)
    record: dict = {'model': name, 'batch': BATCH, 'threads': torch.get_num_threads(),
                    'compile': compile,
                    'kernel': None if classical else kernel.available(torch.float32)}
    medians = {subject.backend: subject.medians() for subject in subjects}
    for key in MEASUREMENTS:
        record[key] = {backend: round(values[key], 3) for backend, values in medians.items()}
    reference = medians.get('default.qubit', {}).get('update_ms')
    ratios = {backend: round(reference / values['update_ms'], 1) if reference else None
              for backend, values in medians.items() if backend != 'default.qubit'}
    # the interleaved medians start every call on caches the other backends just used; a
    # training loop runs updates back to back (with env steps between them)
    record['update_ms_back_to_back'] = back_to_back
    record['ratio_vs_default_qubit'] = ratios['qrl_nav']
    record['ratio_vs_default_qubit_by_backend'] = ratios
    record['warmup_s'] = {subject.backend: round(subject.warmup_s, 2) for subject in subjects}
    record['rss_growth_mb'] = {subject.backend: round(subject.rss_growth_mb, 1)
                               for subject in subjects}
    record['peak_rss_mb'] = round(_peak_rss_mb(), 1)
    return record


def scaling(qubits: tuple[int, ...], layers: tuple[int, ...], repeats: int,
            with_pennylane: bool, log=None,
            own_backends: tuple[str, ...] = tuple(OWN_METHODS)) -> list[dict]:
    """
    Critic forward+backward time at batch 64 against qubits and layers (uncompiled).

    :param qubits: circuit widths
    :param layers: circuit depths
    :param repeats: measurements per point
    :param with_pennylane: also time default.qubit up to 10 qubits
    :param log: callable for progress lines, or None
    :param own_backends: this project's backends to time (default: the C kernel and, for
        comparison, 'blocks')
    :return: one record per (backend, qubits, layers)
    """
    batch = random_batch(BATCH)
    points = []
    for n_layers in layers:
        for n_qubits in qubits:
            backends = list(own_backends)
            if with_pennylane and n_qubits <= 10:
                backends.append('default.qubit')
            for backend in backends:
                if log:
                    log(f'scaling: q_{n_qubits}_{n_layers} on {backend}')
                _, critic = build_backend(f'q_{n_qubits}_{n_layers}', backend, compile=False)
                if backend in OWN_METHODS:  # the first call builds the kernel
                    critic(batch['obs'], batch['actions']).sum().backward()
                times = []
                for _ in range(repeats if backend in OWN_METHODS else 2):
                    start = time.perf_counter()
                    critic(batch['obs'], batch['actions']).sum().backward()
                    times.append(1e3 * (time.perf_counter() - start))
                points.append({'backend': backend, 'qubits': n_qubits, 'layers': n_layers,
                               'critic_fb_ms': round(statistics.median(times), 3)})
    return points
