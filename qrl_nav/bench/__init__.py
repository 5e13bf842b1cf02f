# SPDX-License-Identifier: Apache-2.0
"""
``qrl-nav bench``: this project's circuit simulator against PennyLane, side by side.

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

import argparse
import contextlib
import gc
import json
import math
import os
import resource
import statistics
import sys
import time

import torch
from torch import nn

from qrl_nav.models import kernel
from qrl_nav.models.quantum import DEFAULT_METHOD, ENCODING_AXES, ReuploadingCircuit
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
    """Build (once per shape) a PennyLane QNode of the circuit of :mod:`quantum`."""
    key = (device_name, circuit.n_qubits, circuit.n_layers, circuit.n_features,
           circuit.measured)
    if key in _QNODES:
        return _QNODES[key]
    import pennylane as qml

    q, layers, f = circuit.n_qubits, circuit.n_layers, circuit.n_features
    rotations = {'X': qml.RX, 'Y': qml.RY, 'Z': qml.RZ}
    measured = circuit.measured

    @qml.qnode(qml.device(device_name, wires=q), interface='torch',
               diff_method=PENNYLANE_DIFF_METHODS[device_name])
    def run(inputs, initial_weights, weights, lambdas):
        for wire in range(q):
            qml.RX(initial_weights[wire, 0], wires=wire)
            qml.RY(initial_weights[wire, 1], wires=wire)
            qml.RZ(initial_weights[wire, 2], wires=wire)
        for layer in range(layers):
            for wire in range(q):
                for k in range(f):
                    rotations[ENCODING_AXES[k % 3]](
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
        from qrl_nav.ddpg import DDPG, DDPGConfig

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


def bench_stacked(name: str, networks: int, repeats: int) -> dict:
    """
    One DDPG update per network: N single learners against one stack of N, interleaved.

    :param name: a circuit model (q_*)
    :param networks: stack size N
    :param repeats: measurements of each
    :return: ``{'model': 'stacked:<name>', 'networks', 'update_ms_single',
        'update_ms_stacked_per_network', 'ratio'}`` (ratio: single over stacked per network)
    """
    from qrl_nav.ddpg import DDPG, DDPGConfig
    from qrl_nav.models.stacked import stack_actors, stack_critics

    config = DDPGConfig(policy_frequency=1)
    pairs = [build_actor_critic(name, generator=torch.Generator().manual_seed(seed))
             for seed in range(networks)]
    single = DDPG(*pairs[0], config)
    stacked = DDPG(stack_actors([a for a, _ in pairs]), stack_critics([c for _, c in pairs]),
                   config)
    batches = [random_batch(BATCH, seed) for seed in range(networks)]
    stacked_batch = {key: torch.stack([b[key] for b in batches]) for key in batches[0]}
    single.update(batches[0])
    stacked.update(stacked_batch)
    single_ms, stacked_ms = [], []
    with no_gc():
        for _ in range(repeats):
            start = time.perf_counter()
            single.update(batches[0])
            single_ms.append(1e3 * (time.perf_counter() - start))
            start = time.perf_counter()
            stacked.update(stacked_batch)
            stacked_ms.append(1e3 * (time.perf_counter() - start) / networks)
    single_median, stacked_median = statistics.median(single_ms), statistics.median(stacked_ms)
    return {'model': f'stacked:{name}', 'networks': networks,
            'update_ms_single': round(single_median, 3),
            'update_ms_stacked_per_network': round(stacked_median, 3),
            'ratio': round(single_median / stacked_median, 2)}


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


def plot_scaling(points: list[dict], path: str) -> None:
    """
    Write the scaling plot (time against qubits, one line per backend and depth) as PNG.

    :param points: records from :func:`scaling`
    :param path: output file
    """
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6.4, 4.2))
    series = sorted({(point['backend'], point['layers']) for point in points})
    for backend, n_layers in series:
        chosen = [p for p in points if p['backend'] == backend and p['layers'] == n_layers]
        axes.plot([p['qubits'] for p in chosen], [p['critic_fb_ms'] for p in chosen],
                  marker='o', label=f'{backend}, {n_layers} layers')
    axes.set_yscale('log')
    axes.set_xlabel('qubits')
    axes.set_ylabel('critic forward+backward, batch 64 (ms)')
    axes.set_title(f'Circuit simulation cost, {torch.get_num_threads()} thread(s), uncompiled')
    axes.grid(True, which='both', alpha=0.3)
    axes.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def env_steps(steps: int) -> dict | None:
    """Return ``sim_node.env.bench_env_steps`` on 3x3, or None where it is not importable."""
    try:
        from sim_node.env import bench_env_steps
    except ImportError:
        return None
    return bench_env_steps('3x3', steps, 0)


def markdown(records: list[dict]) -> str:
    """
    Format benchmark records as a Markdown table.

    :param records: results of :func:`bench_model`
    :return: the table
    """
    lines = ['| model | backend | actor fwd+bwd ms | critic fwd+bwd ms | act (batch 1) ms | '
             'DDPG update ms | update vs default.qubit |', '|---|---|---:|---:|---:|---:|---:|']
    for record in records:
        reference = record['update_ms'].get('default.qubit')
        for backend in record['update_ms']:
            ratio = (f"{reference / record['update_ms'][backend]:.1f}x" if reference else '')
            lines.append(f"| {record['model']} | {backend} | {record['actor_fb_ms'][backend]:.2f}"
                         f" | {record['critic_fb_ms'][backend]:.2f} | "
                         f"{record['act_ms'][backend]:.2f} | {record['update_ms'][backend]:.2f}"
                         f' | {ratio} |')
    return '\n'.join(lines)


def _bench_command(args: argparse.Namespace) -> int:
    torch.set_num_threads(args.threads)
    use_compile = args.compile if args.compile is not None else not args.quick
    models = args.models or (QUICK_MODELS if args.quick else DEFAULT_MODELS)
    for name in models:
        parse_model_name(name)
    # qrl_nav always runs: the JSON's ratio_vs_default_qubit is its ratio
    backends = ('qrl_nav', *[b for b in args.backends if b in OWN_METHODS and b != 'qrl_nav'])
    pennylane = [b for b in args.backends if b not in OWN_METHODS]
    if pennylane and not args.no_pennylane:
        if pennylane_available():
            backends += tuple(pennylane)
        else:
            print('qrl-nav bench: PennyLane is not installed; timing this project only',
                  file=sys.stderr)
    repeats = dict(QUICK_REPEATS if args.quick else REPEATS)
    if args.repeats:
        for backend in OWN_METHODS:
            repeats[backend] = args.repeats

    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    if not kernel.available(torch.float32):
        log("qrl-nav bench: the circuit kernel is unavailable; 'qrl_nav' runs 'blocks'")

    records = [bench_model(name, backends, repeats, compile=use_compile,
                           warm_up_pennylane=not args.quick, log=log) for name in models]
    extra = []
    if args.stacked > 1 and kernel.available(torch.float32):
        extra += [bench_stacked(name, args.stacked, 10 if args.quick else 40) for name in models
                  if parse_model_name(name).family == 'quantum']
    environment = None if args.quick else env_steps(1000)
    if environment:
        extra.append({'model': 'env:3x3', 'steps_per_s': environment.get('steps_per_s')})
    if args.plot:
        qubits = (4, 8, 12) if args.quick else SCALING_QUBITS
        points = scaling(qubits, SCALING_LAYERS, 3 if args.quick else 5,
                         with_pennylane='default.qubit' in backends, log=log,
                         own_backends=tuple(b for b in backends if b in OWN_METHODS))
        plot_scaling(points, args.plot)
        log(f'wrote {args.plot}')
    if args.json:
        print(json.dumps(records + extra))
    else:
        print(markdown(records))
        for record in records:
            for backend, value in record.get('update_ms_back_to_back', {}).items():
                print(f"{record['model']} {backend}: {value:.2f} ms per update back to back")
        for record in extra:
            if record['model'].startswith('stacked:'):
                print(f"\n{record['model'][8:]}, {record['networks']} networks stacked: "
                      f"{record['update_ms_stacked_per_network']:.2f} ms per network's update "
                      f"against {record['update_ms_single']:.2f} ms alone "
                      f"({record['ratio']:.2f}x)")
        if environment:
            print(f"\nenvironment: {environment.get('steps_per_s', 0.0):.0f} steps/s (3x3)")
        print(f'\nqrl_nav: {DEFAULT_METHOD!r} (C kernel); qrl_nav_torch: '
              f"{OWN_METHODS['qrl_nav_torch']!r}, compile: {use_compile}")
        print(f'peak memory: {_peak_rss_mb():.0f} MiB; threads: {torch.get_num_threads()}')
    return 0


def run_bench_topics(args: argparse.Namespace) -> int:
    """Time nodes over topics: lockstep steps/s and the DDS round trip, on loopback."""
    from qrl_nav.trainer_node import bench_lockstep
    from qrl_nav.transport.dds import bench_round_trip

    load_before = os.getloadavg()[0]
    records = {'round_trip': bench_round_trip(args.round_trips),
               'lockstep': [bench_lockstep(args.steps, scan_rays=rays) for rays in args.scan_rays],
               'load_average_before': round(load_before, 2)}
    if args.json:
        print(json.dumps(records))
        return 0
    trip = records['round_trip']
    print(f'DDS round trip (loopback, {trip["payload_bytes"]} B): median '
          f'{trip["median_us"]:.0f} us, p99 {trip["p99_us"]:.0f} us')
    for rays, lockstep in zip(args.scan_rays, records['lockstep']):
        print(f'lockstep sim_node + agent_node, {rays} rays: {lockstep["steps_per_s"]:.0f} '
              f'steps/s ({lockstep["steps_per_s_cpu_bound"]:.0f} if CPU-bound alone)')
    print(f'load average before: {load_before:.2f} on {os.cpu_count()} cores')
    return 0


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """
    Register ``qrl-nav bench`` and ``qrl-nav bench-topics``.

    :param subparsers: the ``qrl-nav`` subparsers
    """
    parser = subparsers.add_parser(
        'bench', help='time the circuit simulators against PennyLane',
        description=__doc__.split('\n\n')[1].replace('\n', ' '))
    parser.add_argument('--models', nargs='+', metavar='NAME',
                        help=f'models (default: {" ".join(DEFAULT_MODELS)})')
    parser.add_argument('--quick', action='store_true',
                        help=f'{" ".join(QUICK_MODELS)}, few repeats, qrl_nav_torch '
                             'uncompiled, no PennyLane warm-up: under a minute on an idle '
                             'machine')
    parser.add_argument('--json', action='store_true', help='print JSON records')
    parser.add_argument('--plot', metavar='FILE.png', help='write the scaling plot')
    parser.add_argument('--no-pennylane', action='store_true',
                        help='time this project only')
    parser.add_argument('--backends', nargs='+', choices=BACKENDS, default=list(BACKENDS),
                        help='backends to time (default: all; qrl_nav always runs)')
    parser.add_argument('--compile', dest='compile', action='store_true', default=None,
                        help='torch.compile the qrl_nav_torch circuits (default unless '
                             '--quick; the C kernel of qrl_nav is compiled already)')
    parser.add_argument('--no-compile', dest='compile', action='store_false')
    parser.add_argument('--threads', type=int, default=1, help='torch threads (default 1)')
    parser.add_argument('--stacked', type=int, default=4, metavar='N',
                        help='also time N circuit networks updated as one stack against one '
                             'alone (train --seeds; default 4, 0 to skip)')
    parser.add_argument('--repeats', type=int, default=0,
                        help='measurements of this project per operation')
    parser.set_defaults(func=_bench_command)

    topics = subparsers.add_parser(
        'bench-topics', help='lockstep steps/s over topics and the DDS round trip (loopback)')
    topics.add_argument('--steps', type=int, default=500, help='lockstep steps to time')
    topics.add_argument('--scan-rays', type=int, nargs='+', default=[360, 24])
    topics.add_argument('--round-trips', type=int, default=1000)
    topics.add_argument('--json', action='store_true')
    topics.set_defaults(func=run_bench_topics)


__all__ = ['PennyLaneCircuit', 'add_commands', 'bench_model', 'build_backend']
