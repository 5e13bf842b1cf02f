# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""MazeEnv and World: Gymnasium API, determinism, physics facts, collision rule, mazes."""

import math
import subprocess
import sys

import gymnasium
from gymnasium.utils.env_checker import check_env
import numpy as np
import pytest

from qrl_nav.bench.env import bench_env_steps
from qrl_nav.errors import ConfigError
from qrl_nav.mdp.features import observation
from qrl_nav.mdp.reward import RewardConfig
import sim_node  # noqa: F401 - registers the Gymnasium ids
from sim_node.env import MazeEnv
from sim_node.mazes import known_mazes, load_maze
from sim_node.world import World

MAZE_YAML = """
size: 3
start: {xy: [0.5, 0.5], yaw_rad: 0.0}
goal: {xy: [2.5, 2.5], radius_m: 0.4}
boxes:
  - {center: [0.5, 1.5], half_extents: [0.5, 0.5]}
cylinders:
  - {center: [2.0, 0.5], radius_m: 0.2}
"""


@pytest.fixture(scope='module')
def env3():
    env = MazeEnv('3x3')
    yield env
    env.close()


def test_check_env_passes():
    env = MazeEnv('4x4', render_mode='rgb_array')
    try:
        check_env(env)
    finally:
        env.close()


@pytest.mark.parametrize('env_id, maze', [('qrl_nav/Maze3x3-v0', '3x3'),
                                          ('qrl_nav/Maze4x4-v0', '4x4'),
                                          ('qrl_nav/Maze5x5-v0', '5x5')])
def test_registered_ids(env_id, maze):
    env = gymnasium.make(env_id)
    try:
        assert env.unwrapped.maze.name == maze
        obs, info = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        assert info['pose'] == pytest.approx((0.5, 0.5, 0.0))
    finally:
        env.close()


def test_an_id_naming_the_module_makes_the_env_in_a_fresh_process():
    """Gymnasium 1.x has no plugin entry points: 'sim_node:<id>' imports the module first."""
    probe = ("import gymnasium, sys\n"
             "assert 'sim_node' not in sys.modules\n"
             "env = gymnasium.make('sim_node:qrl_nav/Maze3x3-v0')\n"
             "print(env.spec.max_episode_steps, env.unwrapped.maze.name)\n")
    result = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.split()[-2:] == ['100', '3x3']


def test_generic_id_takes_maze_argument():
    env = gymnasium.make('qrl_nav/Maze-v0', maze='maze_5x5', max_steps=7)
    try:
        assert env.unwrapped.maze.name == '5x5' and env.unwrapped.max_steps == 7
    finally:
        env.close()


def test_spaces(env3):
    assert env3.action_space.shape == (2,) and env3.action_space.dtype == np.float32
    assert env3.action_space.low.tolist() == [0.0, 0.0]
    assert env3.action_space.high.tolist() == [10.0, 10.0]
    assert env3.observation_space.shape == (6,)
    assert env3.observation_space.dtype == np.float32


def test_initial_observation(env3):
    obs, info = env3.reset(seed=0)
    # At (0.5, 0.5) facing +x in 3x3: the wall ahead is 2.5 m away (0.5 of 5 m); the
    # -pi/4 ray hits the floor wall 0.5 * sqrt(2) m away; at rest f5 = 0, f6 = 0.5.
    assert obs[1] == pytest.approx(0.5, abs=1e-4)
    assert obs[0] == pytest.approx(math.sqrt(2) * 0.5 / 5.0, abs=1e-4)
    assert obs[3:].tolist() == pytest.approx([0.0, 0.0, 0.5])
    assert info['distance_m'] == pytest.approx(2 * math.sqrt(2))
    assert not info['success'] and not info['collision']


def rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    trace = [obs]
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        trace.append(np.append(obs, [reward, terminated, truncated, *info['pose']]))
        if terminated or truncated:
            break
    return trace


def test_same_seed_same_rollout_and_history_independence():
    actions = np.random.default_rng(3).uniform(0, 10, (25, 2)).astype(np.float32)
    other = np.random.default_rng(4).uniform(0, 10, (25, 2)).astype(np.float32)
    kwargs = {'start_noise_m': 0.05, 'start_noise_yaw_rad': 0.1}
    first, second = MazeEnv('3x3', **kwargs), MazeEnv('3x3', **kwargs)
    try:
        reference = rollout(first, 7, actions)
        rollout(second, 11, other)  # a different history must not leak into the next one
        repeat = rollout(second, 7, actions)
        assert len(reference) == len(repeat)
        for a, b in zip(reference, repeat):
            np.testing.assert_array_equal(a, b)
        # Start noise is drawn from the seed: another seed starts elsewhere.
        assert not np.array_equal(rollout(second, 8, actions[:1])[0], reference[0])
    finally:
        first.close()
        second.close()


def test_no_contact_state_survives_a_reset():
    # Bullet's contact caches outlived resetBasePosition: this one-step history moved the
    # next seeded episode by 0.4 mm (found by gymnasium's check_env on the CI machine).
    action = np.array([7.0, 3.0], dtype=np.float32)
    histories = [[(0.2316124, 5.7313046)]]
    histories += [list(np.random.default_rng(seed).uniform(0, 10, (1 + seed % 5, 2)))
                  for seed in range(12)]
    env = MazeEnv('4x4')
    try:
        env.reset(seed=123)
        reference = env.step(action)[0].copy()
        for seed, history in enumerate(histories):
            env.reset(seed=seed + 200)
            for wheels in history:
                env.step(np.asarray(wheels, dtype=np.float32))
            env.reset(seed=123)
            np.testing.assert_array_equal(env.step(action)[0], reference)
    finally:
        env.close()


def test_reset_pose_option_and_bad_pose(env3):
    _, info = env3.reset(options={'pose': (1.5, 2.5, math.pi / 2)})
    assert info['pose'] == pytest.approx((1.5, 2.5, math.pi / 2), abs=1e-9)
    with pytest.raises(ValueError, match='obstacle'):
        env3.reset(options={'pose': (0.5, 1.5, 0.0)})


def test_nan_and_malformed_actions_raise(env3):
    env3.reset(seed=0)
    with pytest.raises(ValueError, match='NaN'):
        env3.step(np.array([np.nan, 1.0], dtype=np.float32))
    with pytest.raises(ValueError, match='2 values'):
        env3.step(np.zeros(3, dtype=np.float32))


def test_out_of_range_actions_are_clipped():
    results = []
    for action in ([25.0, -3.0], [10.0, 0.0]):
        env = MazeEnv('3x3')
        try:
            env.reset(seed=0)
            obs, reward, _, _, info = env.step(np.array(action, dtype=np.float32))
            results.append((obs, reward, info['pose'], info['wheel_speeds']))
        finally:
            env.close()
    np.testing.assert_array_equal(results[0][0], results[1][0])
    assert results[0][1:] == results[1][1:]
    assert results[0][3] == (10.0, 0.0)


def test_obs_equals_full_scan_features(env3):
    # The env casts only the three feature rays; a node computes the features from the
    # full published scan: they must agree exactly.
    env3.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(6):
        obs, _, terminated, truncated, info = env3.step(rng.uniform(0, 10, 2))
        world = env3.world
        full = world.scan()
        assert full.shape == (360,) and full.dtype == np.float32
        assert not np.isnan(full).any()
        expected = observation(full, world.scan_angle_min, world.scan_angle_increment,
                               world.pose()[2], *world.velocity(), env3.features)
        np.testing.assert_array_equal(obs, expected)
        if terminated or truncated:
            env3.reset()


def test_physics_facts_match_the_predecessor():
    # Issue and FINDINGS: full speed ~0.175-0.18 m per action; (5, -5) ~44 degrees; a
    # one-wheel turn ~0.76-0.78 rad per action (after the first, accelerating, action).
    world = World('5x5')
    try:
        world.reset(1.5, 3.0, 0.0)
        world.step(10.0, 10.0)
        x0, y0, _ = world.pose()
        world.step(10.0, 10.0)
        x1, y1, _ = world.pose()
        assert math.hypot(x1 - x0, y1 - y0) == pytest.approx(0.175, abs=0.006)
        assert world.velocity() == pytest.approx((0.35, 0.0), abs=0.01)
        world.reset(2.5, 4.0, 0.0)
        world.step(5.0, -5.0)
        yaw0 = world.pose()[2]
        world.step(5.0, -5.0)
        assert math.degrees(yaw0 - world.pose()[2]) == pytest.approx(44.0, abs=1.5)
        world.reset(2.5, 4.0, 0.0)
        world.step(0.0, 10.0)
        yaw0 = world.pose()[2]
        world.step(0.0, 10.0)
        turn_rad = world.pose()[2] - yaw0
        assert turn_rad == pytest.approx(0.76, abs=0.03) and turn_rad > 0  # left, REP 103
    finally:
        world.close()


@pytest.mark.parametrize('drive_model', ['physics', 'kinematic'])
def test_collision_terminates_with_penalty(drive_model):
    env = MazeEnv('3x3', drive_model=drive_model)
    try:
        env.reset(options={'pose': (2.5, 0.5, 0.0)})  # 0.324 m from the east wall
        for _ in range(5):
            _, reward, terminated, truncated, info = env.step(np.array([10, 10], np.float32))
            if terminated:
                break
        assert terminated and not truncated and info['collision'] and not info['success']
        assert reward == -1.0
        # The action stopped at the first contact: the robot touches the wall.
        assert env.maze.clearance_m(*info['pose'][:2]) == pytest.approx(0.176, abs=0.01)
    finally:
        env.close()


@pytest.mark.parametrize('drive_model', ['physics', 'kinematic'])
def test_mid_action_graze_is_a_collision(tmp_path, drive_model):
    # A cylinder beside a straight run: 6 mm of overlap at mid-action, clear at both ends.
    # Contact is checked every 10 ms physics step, so this is a collision.
    start_x, start_y = 1.0, 1.0
    lateral_m = 0.176 + 0.2 - 0.006
    layout = f'size: 3\nstart: {{xy: [{start_x}, {start_y}]}}\ngoal: {{xy: [2.5, 2.5]}}\n'
    open_file, maze_file = tmp_path / 'maze_open.yaml', tmp_path / 'maze_graze.yaml'
    open_file.write_text(layout)
    maze_file.write_text(layout + f'cylinders:\n  - {{center: [{start_x + 0.084}, '
                         f'{start_y + lateral_m}], radius_m: 0.2}}\n')
    open_world = World(open_file, drive_model=drive_model)
    graze_world = World(maze_file, drive_model=drive_model)
    try:
        open_world.reset(start_x, start_y, 0.0)
        assert not open_world.step(10.0, 10.0)
        end_x, end_y, _ = open_world.pose()
        cylinder = load_maze(maze_file).cylinders[0]
        # Same motion in the open: the robot's end pose would not touch the cylinder...
        assert cylinder.distance_m(end_x, end_y) > 0.176
        graze_world.reset(start_x, start_y, 0.0)
        # ... but its path did.
        assert graze_world.step(10.0, 10.0)
        assert graze_world.pose()[0] < end_x - 0.03
    finally:
        open_world.close()
        graze_world.close()


def test_kinematic_model_drives_the_exact_arc():
    world = World('5x5', drive_model='kinematic')
    try:
        world.reset(1.5, 3.0, 0.0)
        assert not world.step(10.0, 10.0)
        assert world.pose() == pytest.approx((1.675, 3.0, 0.0))
        assert world.velocity() == pytest.approx((0.35, 0.0))
        assert not world.step(0.0, 10.0)
        turn_rad = 0.35 / 0.23 * 0.5
        radius_m = 0.175 / (0.35 / 0.23)
        assert world.pose() == pytest.approx(
            (1.675 + radius_m * math.sin(turn_rad), 3.0 + radius_m * (1 - math.cos(turn_rad)),
             turn_rad))
        assert world.sim_time_s == pytest.approx(1.0)
    finally:
        world.close()


@pytest.mark.parametrize('drive_model, n_actions', [('physics', 40), ('kinematic', 300)])
def test_skipping_contact_queries_far_from_obstacles_changes_nothing(drive_model,
                                                                      n_actions):
    actions = np.random.default_rng(5).uniform(0, 10, (n_actions, 2))
    traces = []
    for skip in (True, False):
        world = World('5x5', drive_model=drive_model)
        if not skip:
            world._clearance_m = lambda: -1.0  # always query contacts
        try:
            trace, collisions = [], 0
            for action in actions:
                collided = world.step(*action)
                trace.append((collided, world.pose()))
                if collided:
                    collisions += 1
                    world.reset(*world.maze.start_xy, 0.0)
            traces.append(trace)
        finally:
            world.close()
    assert collisions > 0  # the comparison covered collisions
    assert traces[0] == traces[1]


def test_goal_ends_episode_with_success():
    env = MazeEnv('3x3', reward=RewardConfig())
    try:
        env.reset(options={'pose': (1.95, 2.5, 0.0)})  # 0.55 m from the goal centre
        _, reward, terminated, _, info = env.step(np.array([10, 10], np.float32))
        assert terminated and info['success'] and reward == 10.0
        assert info['distance_m'] <= 0.4
    finally:
        env.close()


def test_truncation_at_max_steps():
    env = MazeEnv('3x3', max_steps=3)
    try:
        env.reset(seed=0)
        flags = [env.step(np.zeros(2, np.float32))[2:4] for _ in range(3)]
        assert flags == [(False, False), (False, False), (False, True)]
    finally:
        env.close()


def test_render_rgb_array(env3):
    env3.render_mode = 'rgb_array'
    try:
        env3.reset(seed=0)
        frame = env3.render()
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    finally:
        env3.render_mode = None


def test_bench_env_steps_reports_rate():
    result = bench_env_steps('3x3', steps=20, seed=0)
    assert result['steps'] == 20 and result['steps_per_s'] > 0
    assert result['episodes'] >= 1


# -- mazes ----------------------------------------------------------------------------

def test_known_mazes_and_names():
    assert {'3x3', '4x4', '5x5'} <= set(known_mazes())
    assert load_maze('maze_4x4').name == load_maze('4x4').name == '4x4'
    maze = load_maze('5x5')
    assert len(maze.boxes) == 4 and len(maze.cylinders) == 3
    assert maze.cylinders[0].radius_m == 0.7 and maze.goal_xy == (4.5, 4.5)


def test_unknown_maze_lists_known_ones():
    with pytest.raises(ConfigError, match='3x3, 4x4, 5x5'):
        load_maze('6x6')


@pytest.mark.parametrize('text, match', [
    ('size: 3\ngoal: {xy: [2.5, 2.5]}\n', 'start'),
    ('size: 3\nstart: {xy: [0.5, 0.5]}\ngoal: {radius_m: 0.4}\n', 'goal.xy'),
    ('start: {xy: [0.5, 0.5]}\ngoal: {xy: [2.5, 2.5]}\n', 'size'),
    ('size: 3\nstart: {xy: [0.5, 0.5]}\ngoal: {xy: [2.5, 2.5]}\n'
     'boxes:\n  - {center: [1.5, 1.5]}\n', r'boxes\[0\].half_extents'),
    ('size: 3\nstart: {xy: [0.5, 0.5]}\ngoal: {xy: [2.5, 2.5]}\ncolour: red\n', 'colour'),
    ('size: 3\nstart: {xy: [0.5, 0.5]}\ngoal: {xy: [3.5, 2.5]}\n', 'goal.*outside'),
    ('size: 3\nstart: {xy: [0.5, 0.5]}\ngoal: {xy: [2.5, 2.5]}\n'
     'cylinders:\n  - {center: [0.6, 0.6], radius_m: 0.2}\n', r'start.*cylinders\[0\]'),
    ('size: 3\nstart: {xy: [0.5, 1.5]}\ngoal: {xy: [2.5, 2.5]}\n'
     'boxes:\n  - {center: [0.5, 1.5], half_extents: [0.5, 0.5]}\n', r'start.*boxes\[0\]'),
    ('size: 3\nstart: {xy: [0.5, 0.5]}\ngoal: {xy: [2.5, 2.5, 1]}\n', 'goal.xy'),
    ('size: 3\nstart: [0.5, 0.5]\ngoal: {xy: [2.5, 2.5]}\n', 'start'),
    ('size: 3\nstart: {xy: [0.1, 0.5]}\ngoal: {xy: [2.5, 2.5]}\n', 'wall'),
])
def test_bad_maze_files_name_the_key_or_object(tmp_path, text, match):
    path = tmp_path / 'maze_bad.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_maze(path)


def test_user_maze_file_loads_and_runs(tmp_path):
    path = tmp_path / 'maze_custom.yaml'
    path.write_text(MAZE_YAML)
    maze = load_maze(path)
    assert maze.name == 'custom' and maze.goal_radius_m == 0.4
    env = MazeEnv(path)
    try:
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
    finally:
        env.close()


def test_maze_path_environment_variable(tmp_path, monkeypatch):
    (tmp_path / 'maze_mine.yaml').write_text(MAZE_YAML)
    monkeypatch.setenv('QRL_NAV_MAZE_PATH', str(tmp_path))
    assert 'mine' in known_mazes()
    assert load_maze('mine').cylinders[0].center_xy == (2.0, 0.5)


def test_bad_env_arguments():
    with pytest.raises(ValueError, match='start_noise_m'):
        MazeEnv('3x3', start_noise_m=0.5)  # the start has 0.324 m clearance
    with pytest.raises(ValueError, match='render_mode'):
        MazeEnv('3x3', render_mode='human')
    with pytest.raises(ValueError, match='drive_model'):
        World('3x3', drive_model='teleport')
    with pytest.raises(ConfigError, match='known mazes'):
        MazeEnv('maze_9x9')


def test_start_noise_stays_within_bounds():
    env = MazeEnv('3x3', start_noise_m=0.05, start_noise_yaw_rad=0.1)
    try:
        poses = [env.reset(seed=seed)[1]['pose'] for seed in range(20)]
    finally:
        env.close()
    offsets = np.array(poses) - np.array([0.5, 0.5, 0.0])
    assert np.all(np.abs(offsets[:, :2]) <= 0.05) and np.all(np.abs(offsets[:, 2]) <= 0.1)
    assert offsets[:, :2].std() > 0.01  # it does vary
