# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
``qrl-nav sweep``: a grid of runs on Ray, resumable, with one progress line.

``qrl-nav sweep SWEEP.yaml --out DIR`` validates the sweep file (:mod:`.spec`), writes
each cell's TrainConfig to ``DIR/configs/<model>_<maze>.yaml``, reads every run's phase
from disk and submits one Ray task (:func:`qrl_nav.sweep.task.run_task`) per run, or per
(model, maze) whose new seeds stack into one process (asked of
:mod:`qrl_nav.models.stacked`). Started again with the same command after any stop, it
skips finished runs and continues the others from their checkpoints. Ray is a local
instance started for the sweep (on 127.0.0.1, no dashboard, one task slot per CPU) or,
with ``--address``, an existing cluster whose nodes see DIR and the same checkout.

State on disk: ``DIR/sweep.json`` (the spec, the code's commit, per run its state and
error, the overhead of every session), ``DIR/sweep.lock`` (held by the running sweep;
a second one on DIR is refused), ``DIR/<run>/run.lock`` (held by the task and trainer
of a run in progress). ``qrl-nav sweep --status DIR`` reads these from anywhere.
"""

import argparse
import ipaddress
import json
import os
from pathlib import Path
import signal
import socket
import sys
import time

import yaml

from qrl_nav.errors import ConfigError
from qrl_nav.sweep.report import (
    ProgressLine,
    format_duration,
    format_progress,
    indent,
    overhead_summary,
)
from qrl_nav.sweep.spec import SweepSpec, load_sweep
from qrl_nav.sweep.state import (
    LOCK_NAME,
    SWEEP_LOCK,
    FileLock,
    LockBusy,
    lock_held,
    measure,
    read_state,
    run_phase,
    write_state,
)
from qrl_nav.sweep.task import code_version, run_task

POLL_S = 1.0
"""Seconds between progress updates."""

OBJECT_STORE_BYTES = 100 * 2**20
"""The local Ray's object store: tasks pass small dicts only (Ray reserves 30 % of RAM)."""

TASK_RETRIES = 2
"""Ray re-runs a task whose worker or node died (it resumes from the checkpoints)."""


# --- planning ------------------------------------------------------------------------
def stacks(config: dict) -> bool:
    """Return whether seeds of this configuration train stacked in one process."""
    from qrl_nav.learner.checkpoint import model_options
    from qrl_nav.models.stacked import stack_actors, stack_critics
    from qrl_nav.models.zoo import build_actor_critic

    pairs = [build_actor_critic(config['model'], **model_options(config)) for _ in range(2)]
    try:
        stack_actors([actor for actor, _ in pairs])
        stack_critics([critic for _, critic in pairs])
    except ValueError:
        return False
    return True


def check_runs(spec: SweepSpec, out: Path) -> None:
    """Refuse a DIR whose started runs were trained with another configuration."""
    from qrl_nav.learner.config import TrainConfig

    for run in spec.runs():
        run_dir = out / run.name
        if run_phase(run_dir) == 'new' or not (run_dir / 'config.yaml').is_file():
            continue
        saved = TrainConfig.from_yaml(run_dir / 'config.yaml').to_dict()
        wanted = spec.config_dict(run.model, run.maze, run.seed)
        differ = {key: (saved[key], wanted[key]) for key in wanted if saved[key] != wanted[key]}
        if differ:
            raise ConfigError(f'{run_dir} holds a run with other settings than {spec.path} '
                              f'(key: (run, sweep file)): {differ}; move it away or use '
                              f'another --out')


def write_configs(spec: SweepSpec, out: Path) -> dict[tuple[str, str], Path]:
    """Write each (model, maze)'s TrainConfig, less the seed, for ``train --config``."""
    (out / 'configs').mkdir(parents=True, exist_ok=True)
    paths = {}
    for model in spec.models:
        for maze, label in zip(spec.mazes, spec.maze_labels):
            config = spec.config_dict(model, maze, spec.seeds[0])
            del config['seed']
            path = out / 'configs' / f'{model}_{label}.yaml'
            path.write_text(yaml.safe_dump(config, sort_keys=False))
            paths[(model, label)] = path
    return paths


def rounds(seeds: tuple[int, ...], stack: int | None) -> list[tuple[int, ...]]:
    """Split a sweep's seeds into rounds of ``stack`` (None: one round of all)."""
    size = stack or len(seeds)
    return [seeds[start:start + size] for start in range(0, len(seeds), size)]


def plan(spec: SweepSpec, out: Path, configs: dict, code: str | None,
         stack: bool) -> tuple[list[dict], dict]:
    """
    Plan the tasks for the runs not done, in the sweep's order, and sweep.json's run table.

    Each (model, maze)'s seeds fall into rounds (:func:`rounds`); a round's new runs are one
    stacked task where the model stacks, else one task each.

    :return: (tasks for :func:`run_task`, in submission order; run name -> {'model',
        'maze', 'seed', 'steps', 'group' (runs sharing its process), 'state', 'error'})
    """
    cells: dict[tuple[str, str], list] = {}
    for run in spec.runs():
        cells.setdefault((run.model, run.maze_label), []).append(run)
    ordered, runs, probed = [], {}, {}
    for model, label in cells:
        cell = cells[(model, label)]
        config = spec.config_dict(model, cell[0].maze, cell[0].seed)
        groups = []
        for index, seeds in enumerate(rounds(spec.seeds, spec.stack)):
            todo = [run for run in cell
                    if run.seed in seeds and run_phase(out / run.name) != 'done']
            stacked = stack and len(todo) > 1 and \
                all(run_phase(out / run.name) == 'new' for run in todo)
            if stacked:
                key = (model, config['feature_scaling'], config['circuit_actor_output'])
                if key not in probed:
                    probed[key] = stacks(config)
                stacked = probed[key]
            for group in [todo] if stacked else [[run] for run in todo]:
                groups.append(group)
                task = {'runs': [{'name': run.name, 'dir': str(out / run.name),
                                  'seed': run.seed} for run in group],
                        'stacked': stacked, 'config': str(configs[(model, label)]),
                        'prefix': str(out / f'{model}_{label}'), 'out': str(out),
                        'code': code, 'submitted': None}
                ordered.append(((index, label, model), task))
        for run in cell:
            group = next((len(g) for g in groups if run in g), 1)
            done = run_phase(out / run.name) == 'done'
            runs[run.name] = {'model': model, 'maze': label, 'seed': run.seed,
                              'steps': spec.steps, 'group': group,
                              'state': 'done' if done else 'pending', 'error': None}
    # 'mazes': maze by maze, so a sweep stopped part-way has whole columns of Table 1 done,
    # each maze's circuit models (the sweep file lists them first, the slowest) first.
    # 'seeds': round by round, then maze by maze, so every cell gets a round's seeds first.
    maze_rank = {label: rank for rank, label in enumerate(spec.maze_labels)}
    model_rank = {model: rank for rank, model in enumerate(spec.models)}

    def rank(item: tuple) -> tuple:
        (index, label, model), _ = item
        cell = (maze_rank[label], model_rank[model])
        return (index, *cell) if spec.order == 'seeds' else (*cell, index)

    return [task for _, task in sorted(ordered, key=rank)], runs


# --- Ray -----------------------------------------------------------------------------
def is_loopback(address: str) -> bool:
    """Return whether a Ray address (``host:port`` or ``ray://host:port``) is this machine."""
    host = address.split('://', 1)[-1].rsplit(':', 1)[0].strip('[]')
    if host == 'localhost':
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def start_ray(address: str | None, cpus: int | None):
    """
    Start a local Ray on 127.0.0.1 without dashboard, or join the cluster at `address`.

    :return: (the ray module, {'address', 'ray_start_s', 'cpus'})
    """
    # Ray reads both when imported. Unless the second is 0, Ray 2.60 replaces 127.0.0.1 by
    # eth0's address: its runtime-env agent listened there, and a driver told to join
    # 127.0.0.1:PORT dialled eth0 (measured). A cluster elsewhere needs real addresses.
    os.environ.setdefault('RAY_USAGE_STATS_ENABLED', '0')  # nothing leaves the machine
    if address is None or is_loopback(address):
        os.environ['RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER'] = '0'
    if address is None:
        # Ray's memory monitor kills workers when the node's memory passes 95 %, whoever
        # uses it: on a shared machine it killed two sweep tasks of 0.4 GB each while a
        # test suite held 20 GB (retried from their checkpoints, 10k steps lost each).
        # A run's memory is bounded (its replay buffer); the kernel's OOM killer stays.
        os.environ.setdefault('RAY_memory_monitor_refresh_ms', '0')
    try:
        import ray
    except ImportError:
        raise ConfigError('qrl-nav sweep runs on Ray: pip install "qrl_nav[sweep]" '
                          '(ray==2.60.0)') from None
    started = time.perf_counter()
    if address:
        local = {'_node_ip_address': '127.0.0.1'} if is_loopback(address) else {}
        try:
            ray.init(address=address, log_to_driver=False, configure_logging=False, **local)
        except ConnectionError as error:
            raise ConfigError(f'cannot join the Ray cluster at {address} ({error}); one with '
                              f"token authentication (Ray's default) needs RAY_AUTH_MODE=token "
                              f'and its token (~/.ray/auth_token or RAY_AUTH_TOKEN)') from None
    else:
        ray.init(num_cpus=cpus or os.cpu_count(), include_dashboard=False,
                 _node_ip_address='127.0.0.1', object_store_memory=OBJECT_STORE_BYTES,
                 log_to_driver=False, configure_logging=False)
    info = {'address': address or 'local 127.0.0.1', 'ray_start_s': time.perf_counter() - started,
            'cpus': ray.cluster_resources().get('CPU', 0.0)}
    return ray, info


# --- the sweep -----------------------------------------------------------------------
def _task_outcome(ray, ref, task: dict) -> dict:
    try:
        return ray.get(ref)
    except Exception as error:  # noqa: BLE001 (a Ray error of any kind fails the task's runs)
        message = f'the Ray task failed: {type(error).__name__}: {error}'
        return {'runs': {run['name']: {'ok': False, 'error': message, 'action': None}
                         for run in task['runs']}, 'processes': [], 'queued_s': None,
                'prepare_s': None}


def _record(state: dict, session: dict, task: dict, outcome: dict) -> list[str]:
    """Put a task's outcome into sweep.json's state; return the names of failed runs."""
    failed = []
    for name, run in outcome['runs'].items():
        state['runs'][name].update(state='done' if run['ok'] else 'failed', error=run['error'])
        if not run['ok']:
            failed.append(name)
    queued = outcome.get('queued_s')
    session['tasks'].append({
        'runs': [run['name'] for run in task['runs']], 'submitted': task['submitted'],
        'started': None if queued is None else task['submitted'] + queued,
        'finished': outcome.get('finished'), 'prepare_s': outcome.get('prepare_s'),
        'host': outcome.get('host'), 'processes': outcome['processes']})
    return failed


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def submit(ray, tasks: list[dict], cpus_per_run: float) -> dict:
    """Submit every task to Ray; return {object ref: task}."""
    remote = ray.remote(run_task)
    options = {'num_cpus': cpus_per_run, 'max_retries': TASK_RETRIES}
    pending = {}
    for task in tasks:
        task['submitted'] = time.time()
        pending[remote.options(**options).remote(task)] = task
    return pending


def follow(ray, pending: dict, state: dict, session: dict, out: Path,
           line: ProgressLine) -> list[str]:
    """Wait for every task, recording outcomes and updating the progress line."""
    failed, shown = [], 0.0
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_S)
        for ref in ready:
            task = pending.pop(ref)
            for name in _record(state, session, task, _task_outcome(ray, ref, task)):
                failed.append(name)
                line.message(f'FAILED {name}:\n{indent(state["runs"][name]["error"])}')
            write_state(out, state)
        if time.monotonic() - shown >= POLL_S or not pending:
            progress = measure(out, state['runs'], state['slots'])
            key = tuple(progress[k] for k in ('done', 'running', 'failed', 'left'))
            line.update(format_progress(progress), key)
            shown = time.monotonic()
    return failed


def check_code(spec: SweepSpec, out: Path, before: str | None, code: str | None) -> None:
    """Refuse to continue a started sweep with other code: one table, one commit."""
    started = [run.name for run in spec.runs() if run_phase(out / run.name) != 'new']
    if not started or before is None or code is None or before == code:
        return  # nothing trained yet, or a checkout outside git that cannot tell
    raise ConfigError(f'{out}: its {len(started)} started run(s) were trained by code '
                      f'{before}, this checkout is {code}; continue the sweep from its '
                      f'commit (`git worktree add --detach ../sweep-code '
                      f'{before.split("+")[0]}`, a venv there) or pass --other-code to mix '
                      f'them knowingly')


def clear_stale_locks(spec: SweepSpec, out: Path) -> None:
    """Remove the lock files of finished runs that no process holds (a task killed late)."""
    for run in spec.runs():
        lock = out / run.name / LOCK_NAME
        if lock.exists() and run_phase(out / run.name) == 'done' and not lock_held(lock):
            lock.unlink(missing_ok=True)


def begin_session(spec: SweepSpec, out: Path, args: argparse.Namespace) -> tuple:
    """Check DIR, plan the tasks and open this session in sweep.json."""
    check_runs(spec, out)
    code = code_version()
    try:
        state = read_state(out)
    except ValueError:
        state = {'sessions': []}
    if not args.other_code:
        check_code(spec, out, state.get('code'), code)
    clear_stale_locks(spec, out)
    tasks, runs = plan(spec, out, write_configs(spec, out), code, stack=not args.no_stack)
    session = {'started': time.strftime('%Y-%m-%d %H:%M:%S'), 'tasks': [],
               'driver': {'pid': os.getpid(), 'host': socket.gethostname()}}
    state.update(spec=spec.to_dict(), code=code, runs=runs, cpus_per_run=args.cpus_per_run)
    state['sessions'].append(session)
    write_state(out, state)
    if code and '+dirty' in code:
        print(f'warning: the checkout has uncommitted changes ({code}); commit them so the '
              f'sweep can be traced to its code', file=sys.stderr)
    return tasks, state, session


def sweep(spec: SweepSpec, out: Path, args: argparse.Namespace) -> int:
    """Run every unfinished run of a sweep (the sweep lock is held); return the exit code."""
    tasks, state, session = begin_session(spec, out, args)
    runs = state['runs']
    if not tasks:
        print(f'{out}: all {len(runs)} runs are done')
        return 0
    done = sum(run['state'] == 'done' for run in runs.values())
    print(f'{out}: {len(runs)} runs, {done} done, {len(tasks)} task(s) to run')
    ray, info = start_ray(args.address, args.cpus)
    session.update(info)
    state['slots'] = max(1, int(info['cpus'] // args.cpus_per_run))
    line, started = ProgressLine(), time.monotonic()
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        failed = follow(ray, submit(ray, tasks, args.cpus_per_run), state, session, out, line)
    except KeyboardInterrupt:
        line.message(f'interrupted: run the same command to continue {out} from its '
                     f'checkpoints')
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
        line.close()
        stopping = time.perf_counter()
        ray.shutdown()
        session['ray_shutdown_s'] = time.perf_counter() - stopping
        write_state(out, state)
    total = sum(run['state'] == 'done' for run in runs.values())
    print(f'{out}: {total}/{len(runs)} done, {len(failed)} failed in '
          f'{format_duration(time.monotonic() - started)}'
          + (f' ({", ".join(failed)})' if failed else ''))
    print(overhead_summary(session))
    print(f'table: qrl-nav table {out} --paper; figures: qrl-nav plot {out} --paper --out DIR')
    return 1 if failed else 0


def show_status(out: Path, as_json: bool) -> int:
    """Print the progress of a sweep directory (running or stopped) from its files."""
    try:
        state = read_state(out)
    except ValueError as error:
        raise ConfigError(str(error)) from None
    progress = measure(out, state['runs'], state.get('slots', 1))
    running = lock_held(out / SWEEP_LOCK)
    failed = {name: run['error'] for name, run in state['runs'].items()
              if run['state'] == 'failed' and run_phase(out / name) != 'done'
              and not lock_held(out / name / 'run.lock')}
    driver = state['sessions'][-1].get('driver', {}) if state.get('sessions') else {}
    if as_json:
        print(json.dumps({**progress, 'sweep_running': running, 'failed_runs': failed,
                          'code': state.get('code')}))
        return 0
    print(f'{out}: {format_progress(progress)}')
    if running:
        print(f'sweep running: pid {driver.get("pid")} on {driver.get("host")}')
    elif progress['left'] or failed:
        print('no sweep running: start the same command to continue it')
    else:
        print('no sweep running: every run is done')
    for name, error in failed.items():
        print(f'FAILED {name}: {(error or "").splitlines()[-1] if error else ""}')
    return 0


def run_command(args: argparse.Namespace) -> int:
    if args.status:
        return show_status(Path(args.status), args.json)
    if not args.spec:
        raise ConfigError('sweep: name a sweep file (qrl-nav sweep SWEEP.yaml --out DIR) or '
                          '--status DIR')
    if args.cpus_per_run <= 0 or (args.cpus is not None and args.cpus < 1):
        raise ConfigError(f'sweep: --cpus-per-run must be > 0 and --cpus >= 1, got '
                          f'{args.cpus_per_run} and {args.cpus}')
    spec = load_sweep(args.spec)
    out = Path(args.out or Path('runs') / Path(args.spec).stem).resolve()
    out.mkdir(parents=True, exist_ok=True)
    lock = FileLock(out / SWEEP_LOCK)
    try:
        lock.acquire()
    except LockBusy:
        raise ConfigError(f'{out} is being swept already ({lock.holder()}); '
                          f'`qrl-nav sweep --status {out}` shows its progress') from None
    try:
        return sweep(spec, out, args)
    finally:
        lock.release()


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'sweep', help='train a grid of runs (a sweep file) on Ray, resumably',
        description='Train every (model, maze, seed) of a sweep file as an ordinary run '
                    'directory in --out, on a local Ray or a cluster; run the same command '
                    'again after any stop to continue.')
    parser.add_argument('spec', nargs='?', metavar='SWEEP.yaml',
                        help='e.g. config/sweeps/table1.yaml')
    parser.add_argument('--out', metavar='DIR', help='default runs/<sweep file name>')
    parser.add_argument('--status', metavar='DIR',
                        help='progress of the sweep in DIR, running here, elsewhere or not')
    parser.add_argument('--json', action='store_true', help='with --status: one JSON object')
    parser.add_argument('--address', help='join this Ray cluster (e.g. auto or '
                                          'ray://head:10001); default: a local Ray on '
                                          '127.0.0.1 for this sweep')
    parser.add_argument('--cpus', type=int, help='CPUs of the local Ray (default: all)')
    parser.add_argument('--cpus-per-run', type=float, default=1.0,
                        help='CPUs Ray reserves per task (default 1)')
    parser.add_argument('--no-stack', action='store_true',
                        help='one process per seed even where seeds stack (more parallel, '
                             'more CPU)')
    parser.add_argument('--other-code', action='store_true',
                        help='continue a sweep whose started runs came from another commit '
                             '(refused otherwise)')
    parser.set_defaults(func=run_command)
