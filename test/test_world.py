# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""World: the collision rule against exact geometry, contact points, sensing caches."""

import math

import numpy as np
import pytest

from qrl_nav.mdp.kinematics import ACTION_PERIOD_S
from sim_node.world import World

# Every wall and obstacle type, head-on, at an angle, at a corner, grazing, slowly and on
# an arc: maze, start pose (x, y, yaw), wheel speeds.
CONTACT_CASES = {
    'east wall head-on': ('3x3', (2.4, 0.5, 0.0), (10.0, 10.0)),
    'south wall at 60 degrees': ('3x3', (1.5, 0.5, -math.pi / 3), (10.0, 10.0)),
    'south wall at 30 degrees': ('3x3', (1.5, 0.5, -math.pi / 6), (10.0, 10.0)),
    'north wall at 15 degrees': ('3x3', (1.5, 2.5, math.pi / 12), (10.0, 10.0)),
    'box face': ('3x3', (1.5, 1.5, 0.0), (10.0, 10.0)),
    'box corner': ('3x3', (1.5, 0.5, math.pi / 4), (10.0, 10.0)),
    'box face, slowly': ('3x3', (1.5, 1.5, math.pi), (3.0, 3.0)),
    'box, on an arc': ('3x3', (1.5, 2.5, 0.0), (10.0, 7.0)),
    'cylinder head-on': ('4x4', (1.8, 2.6, -math.pi / 2), (10.0, 10.0)),
    'cylinder, grazing': ('4x4', (2.16, 2.7, -math.pi / 2), (10.0, 10.0)),
    'big cylinder': ('5x5', (3.0, 3.4, -math.pi / 2), (10.0, 10.0)),
    'thin box': ('5x5', (4.5, 4.1, -math.pi / 2), (10.0, 10.0)),
}


def drive_into(world, pose, wheels, max_actions=12):
    """
    Drive until the collision; the exact gap to the nearest obstacle after every physics step.

    :return: (gaps in m, index of the physics step whose query reported the contact,
        pose at the contact)
    """
    world.reset(*pose)
    client = world._client
    step_simulation = client.stepSimulation
    gaps = []

    def step_and_measure():
        step_simulation()
        x, y, _ = client.getBasePositionAndOrientation(world._robot_id)[0]
        gaps.append(world.maze.clearance_m(x, y) - world.drive.base_radius_m)

    client.stepSimulation = step_and_measure
    try:
        for _ in range(max_actions):
            if world.step(*wheels):
                return gaps, len(gaps) - 1, world.pose()
    finally:
        client.stepSimulation = step_simulation
    return gaps, None, world.pose()


@pytest.mark.parametrize('case', list(CONTACT_CASES))
def test_contact_fires_one_physics_step_after_the_first_touch(case):
    # Ground truth is the exact geometry (Maze.clearance_m), not Bullet. Bullet reports
    # the contacts it found at the start of a step, so a touch at the end of step i is
    # reported after step i + 1: the same lag as with Bullet's default breaking threshold
    # (which was two steps late at the box corner).
    maze, pose, wheels = CONTACT_CASES[case]
    world = World(maze)
    try:
        gaps, hit, _ = drive_into(world, pose, wheels)
    finally:
        world.close()
    assert hit is not None, f'{case}: no collision'
    first_touch = next(index for index, gap in enumerate(gaps) if gap <= 0.0)
    assert 0 <= hit - first_touch <= 1, (case, first_touch, hit)


@pytest.mark.parametrize('case', list(CONTACT_CASES))
def test_skipped_queries_never_delay_a_contact(case, monkeypatch):
    # A reference world that queries contacts after every physics step collides in the
    # same step and at the same pose.
    maze, pose, wheels = CONTACT_CASES[case]
    results = []
    for query_every_step in (False, True):
        world = World(maze)
        if query_every_step:
            monkeypatch.setattr(world, '_first_reachable_substep', lambda *args: 0)
        try:
            _, hit, contact_pose = drive_into(world, pose, wheels)
        finally:
            world.close()
        results.append((hit, contact_pose))
    assert results[0][0] is not None and results[0] == results[1]


def test_one_contact_point_per_wheel_and_caster_when_rolling():
    # CONTACT_BREAKING_THRESHOLD_M drops a rolling wheel's old contact points (Bullet's
    # default 0.02 m keeps three per wheel): four points, four times three solver rows.
    world = World('5x5')
    try:
        world.reset(1.5, 3.0, 0.0)
        world.step(10.0, 10.0)
        client = world._client
        counts = [len(client.getContactPoints(world._robot_id, world._ground_id, link))
                  for link in (-1, 0, 1)]
    finally:
        world.close()
    assert counts == [2, 1, 1]


def test_scan_of_some_rays_equals_the_full_scan_there():
    # The environment casts its three rays through a float path, the node the full scan
    # through numpy: the same endpoints and ranges, bit for bit, at any pose.
    world = World('5x5')
    try:
        rng = np.random.default_rng(2)
        for x, y, yaw in zip(rng.uniform(0.3, 4.7, 8), rng.uniform(0.3, 4.7, 8),
                             rng.uniform(-math.pi, math.pi, 8)):
            world.reset(x, y, yaw)
            indices = np.sort(rng.choice(360, 5, replace=False))
            full = world.scan()
            some = world.scan(indices)
            np.testing.assert_array_equal(some[indices], full[indices])
            assert np.isnan(np.delete(some, indices)).all()
    finally:
        world.close()


def test_pose_and_velocity_follow_every_step_and_reset():
    # World reads the pose and velocity once per step and caches them: the cache must
    # never hand out the state before a step or a reset.
    world = World('5x5')
    client = world._client
    try:
        for wheels in ((10.0, 10.0), (0.0, 10.0), (4.0, 7.0)):
            world.step(*wheels)
            position, orientation = client.getBasePositionAndOrientation(world._robot_id)
            yaw = client.getEulerFromQuaternion(orientation)[2]
            assert world.pose() == pytest.approx((position[0], position[1], yaw), abs=1e-12)
            linear, angular = client.getBaseVelocity(world._robot_id)
            forward = linear[0] * math.cos(yaw) + linear[1] * math.sin(yaw)
            assert world.velocity() == pytest.approx((forward, angular[2]), abs=1e-12)
        world.reset(2.5, 4.0, 1.0)
        assert world.pose() == pytest.approx((2.5, 4.0, 1.0), abs=1e-12)
        assert world.velocity() == (0.0, 0.0)
    finally:
        world.close()


@pytest.mark.parametrize('physics_dt_s', [0.03, 0.0, -0.01, math.nan, math.inf, 0.6])
def test_a_world_refuses_a_physics_step_that_does_not_divide_an_action(physics_dt_s):
    with pytest.raises(ValueError, match='physics_dt_s'):
        World('3x3', scan_rays=3, physics_dt_s=physics_dt_s)


def test_a_20_ms_world_takes_an_action_in_25_physics_steps():
    world = World('3x3', scan_rays=3, physics_dt_s=0.02)
    steps = []
    world._client.stepSimulation = lambda step=world._client.stepSimulation: (
        steps.append(1), step())[1]
    world.step(5.0, 5.0)
    assert len(steps) == world.substeps_per_action == 25
    assert world.sim_time_s == pytest.approx(ACTION_PERIOD_S)
