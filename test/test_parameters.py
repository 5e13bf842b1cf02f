# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Parameters as both backends keep them: types, widening, ranges, read-only, list prefixes.

The rules are rclpy's (checked against rclpy itself in test_ros2.py), plus integers
widening to floats; every node parameter has a description, and the YAML files only set
declared ones (test_launch.py).
"""

import pytest

from qrl_nav.errors import ConfigError
from qrl_nav.nodes import agent_node, trainer_node
from qrl_nav.transport import parameters
from qrl_nav.transport.parameters import Descriptor, ParameterStore
from sim_node import node as sim_node


def test_types_as_rclpy_infers_them():
    assert [parameters.type_of(v) for v in (True, 3, 3.0, 'x', [1.0, 2.0], [1, 2.5],
                                            ['a'], [True])] == [
        parameters.BOOL, parameters.INTEGER, parameters.DOUBLE, parameters.STRING,
        parameters.DOUBLE_ARRAY, parameters.DOUBLE_ARRAY, parameters.STRING_ARRAY,
        parameters.BOOL_ARRAY]
    with pytest.raises(ConfigError, match='no ROS 2 parameter type'):
        parameters.type_of({'a': 1})


def test_integers_widen_for_floats_only():
    store = ParameterStore('agent_node')
    assert store.declare('max_range_m', 5.0, override=(True, 5)).value == 5.0
    assert isinstance(store.get('max_range_m').value, float)
    assert store.declare('angles', [0.0, 1.0], override=(True, [-1, 0, 1])).value == [
        -1.0, 0.0, 1.0]
    with pytest.raises(ConfigError, match='Wrong parameter type for seed: expected integer'):
        store.declare('seed', 0, override=(True, 1.5))  # a float never narrows
    with pytest.raises(ConfigError, match='Wrong parameter type for lockstep'):
        store.declare('lockstep', False, override=(True, 1))
    with pytest.raises(ConfigError, match='already declared'):
        store.declare('max_range_m', 5.0)


def test_ranges_choices_and_read_only_at_declaration_and_set():
    store = ParameterStore('n')
    store.declare('noise', 0.0, Descriptor('std', low=0.0, high=10.0))
    store.declare('rate_hz', 2.0, Descriptor('rate', read_only=True))
    store.declare('cmd_type', 'twist', Descriptor('msg', choices=('twist', 'twist_stamped')))
    changed = []
    store.post_set_callbacks.append(changed.extend)
    assert store.set_atomically([('noise', 1)]).successful  # an int widens here too
    assert store.get('noise').value == 1.0 and changed[0].value == 1.0
    assert store.set_atomically([('noise', 10.0000001)]).successful  # rclpy's end tolerance
    result = store.set_atomically([('noise', 11.0)])
    assert not result.successful and 'out of range' in result.reason and '10.0' in result.reason
    result = store.set_atomically([('rate_hz', 5.0)])
    assert not result.successful and 'read-only' in result.reason
    result = store.set_atomically([('cmd_type', 'wheels')])
    assert 'one of: twist, twist_stamped' in result.reason
    result = store.set_atomically([('noise', 2.0), ('nothing', 1)])
    assert not result.successful and 'not declared' in result.reason
    assert store.get('noise').value != 2.0  # all or none
    with pytest.raises(ConfigError, match='out of range'):
        ParameterStore('n').declare('x', 1.0, Descriptor(low=0.0, high=2.0), (True, 3.0))


def test_descriptor_fields_give_ros_ranges():
    fields = parameters.descriptor_fields('seed', parameters.INTEGER,
                                          Descriptor('seed', read_only=True, low=0))
    assert fields['integer_range'] == (0, 2**63 - 1, 0) and fields['read_only']
    fields = parameters.descriptor_fields('x', parameters.DOUBLE, Descriptor('x', high=1))
    assert fields['floating_point_range'][1] == 1.0 and 'integer_range' not in fields
    assert 'floating_point_range' not in parameters.descriptor_fields(
        'name', parameters.STRING, Descriptor('name', low=0.0))


def test_list_parameters_as_rclpy():
    store = ParameterStore('trainer_node')
    for name in ('seed', 'ddpg.gamma', 'ddpg.tau', 'ddpg.noise.std'):
        store.declare(name, 1.0)
    assert store.list([], 0) == (['seed', 'ddpg.gamma', 'ddpg.tau', 'ddpg.noise.std'],
                                 ['ddpg', 'ddpg.noise'])
    assert store.list([], 1) == (['seed'], [])
    assert store.list(['ddpg'], 0)[0] == ['ddpg.gamma', 'ddpg.tau', 'ddpg.noise.std']
    assert store.list(['ddpg'], 1)[0] == ['ddpg.gamma', 'ddpg.tau']


@pytest.mark.parametrize('table', [agent_node.PARAMETERS, sim_node.PARAMETERS,
                                   trainer_node.PARAMETERS], ids=['agent', 'sim', 'trainer'])
def test_every_node_parameter_is_described(table):
    for name, param in table.items():
        assert len(param.description) > 10, name
        descriptor = param.descriptor()
        assert descriptor.read_only == (not param.live)
        if param.choices:
            assert param.default in param.choices, name
        if param.low is not None or param.high is not None:
            assert parameters.check_value(name, param.default,
                                          parameters.type_of(param.default), descriptor) == ''
    live = {name for name, param in table.items() if param.live}
    assert live <= {'exploration_noise', 'watchdog_timeout_s', 'cmd_timeout_s',
                    'publish_weights_every', 'answer_timeout_s'}
