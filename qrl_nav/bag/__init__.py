# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""rosbag2-compatible MCAP bags: :class:`BagWriter`, :class:`BagReader`, recovery, replay."""

from qrl_nav.bag.reader import BagReader, odom_path, recover_bag
from qrl_nav.bag.writer import BagWriter, offered_qos

__all__ = ['BagReader', 'BagWriter', 'odom_path', 'offered_qos', 'recover_bag']
