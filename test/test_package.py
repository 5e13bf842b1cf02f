# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""package.xml declares every ROS package the code imports or names a message of."""

import ast
from pathlib import Path
import xml.etree.ElementTree as ElementTree

from qrl_nav.transport.msgs import TYPE_NAMES

REPO = Path(__file__).resolve().parents[1]
ROS_MODULES = {'rclpy', 'launch', 'launch_ros', 'ament_index_python', 'rosbag2_py',
               'builtin_interfaces', 'rcl_interfaces', 'rmw_dds_common'}


def is_ros(module: str) -> bool:
    return module in ROS_MODULES or module.endswith('_msgs')


def imported_ros_packages() -> set[str]:
    found = set()
    for folder in ('qrl_nav', 'sim_node', 'launch'):
        for path in (REPO / folder).rglob('*.py'):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    names = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                    names = [node.module]
                else:
                    continue
                found |= {name.split('.')[0] for name in names if is_ros(name.split('.')[0])}
    return found


def test_package_xml_declares_every_ros_package_used():
    root = ElementTree.parse(REPO / 'package.xml').getroot()
    declared = {element.text for element in root if element.tag in ('exec_depend', 'depend')}
    used = imported_ros_packages() | {name.split('/')[0] for name in TYPE_NAMES.values()}
    assert used >= {'rclpy', 'rcl_interfaces', 'visualization_msgs'}, used  # the scan works
    assert used - declared == set(), f'package.xml lacks {sorted(used - declared)}'
    assert root.find('author').text == 'The qrl_nav authors'
