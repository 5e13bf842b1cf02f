# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""Setup for the qrl_nav ROS 2 package (ament_python) and plain pip installs."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'qrl_nav'
# Pinned: the fake devices' calibration snapshots and the transpiler's routing (the depth
# and CZ counts in docs/results/hardware/) change between releases.
HARDWARE = ['qiskit==2.6.3', 'qiskit-aer==0.18.4', 'qiskit-ibm-runtime==0.51.0']
TRAIN = ['tensorboard', 'matplotlib']
RESULTS = ['scipy', 'statsmodels', 'rliable==1.2.0', 'arch==7.2.0', 'pandas<3']

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={'qrl_nav': ['policies/*.pt', 'config/*.xml', 'config/*.yaml',
                             'models/*.c', 'results/*.csv', 'results/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.xml')),
        ('share/' + package_name + '/config/mazes', glob('config/mazes/*.yaml')),
        ('share/' + package_name + '/config/robots', glob('config/robots/*.yaml')),
        ('share/' + package_name + '/config/sweeps', glob('config/sweeps/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    python_requires='>=3.10',
    install_requires=[
        'numpy',
        'torch',
        'pybullet',
        'gymnasium>=1.0',
        'PyYAML',
        'mcap',
        'zstandard',  # MCAP chunks, decompressed by bag/mcap_scan.py
        'lz4',
        'cyclonedds>=11,<12',
        'tqdm',
    ],
    extras_require={
        # training (qrl-nav train, demo, trainer_node): every run's TensorBoard events, and
        # its plots; a robot that only runs agent_node needs neither
        'train': TRAIN,
        'sweep': [*TRAIN, 'ray==2.60.0'],  # qrl-nav sweep
        # qrl-nav table --paper and claims: intervals, permutation tests, Holm, rliable's
        # aggregates (rliable 1.2 needs arch < 8, and arch 7.2 breaks on pandas 3)
        'results': [*RESULTS, 'matplotlib'],
        # qrl-nav export, evaluate --backend (Qiskit circuits, Aer, IBM fake backends)
        'hardware': HARDWARE,
        # colcon: test/test_ros2.py builds the package as a ROS 2 user does (with ROS 2)
        # pytest-xdist: make test runs two workers, a file per worker (most tests wait on
        # processes and DDS, so two share two cores well)
        'test': ['pytest', 'pytest-cov', 'pytest-xdist', 'hypothesis', 'rosbags',
                 'mcap-ros2-support',
                 'pennylane', 'pennylane-lightning', 'ruff', 'ray==2.60.0',
                 'colcon-common-extensions', *TRAIN, *HARDWARE, *RESULTS,
                 'qiskit-qasm3-import==0.6.0', 'mkdocs-material'],
        'mutation': ['mutmut==3.8.1'],  # make mutation (scripts/mutation.py)
    },
    zip_safe=True,
    maintainer='qrl_nav developers',
    maintainer_email='qrl-nav@example.org',
    description='Quantum, hybrid and classical DDPG navigation for ROS 2',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim_node = sim_node.node:main',
            'agent_node = qrl_nav.nodes.agent_node:main',
            'trainer_node = qrl_nav.nodes.trainer_node:main',
            'qrl-nav = qrl_nav.cli:main',
        ],
    },
)
