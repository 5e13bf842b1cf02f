# SPDX-License-Identifier: Apache-2.0
# The 3x3 maze (Hohenfeld et al. 2024; paper section 3). Units: m, rad; 1 m cells.
# Walls 0.04 m thick and 0.6 m high are added just outside [0, size]^2 by the simulator.
name: '3x3'
size: 3
start: {xy: [0.5, 0.5], yaw_rad: 0.0}
goal: {xy: [2.5, 2.5], radius_m: 0.4}
# Boxes: centre and half-extents in x, y (half-height is always 0.3 m).
boxes:
  - {center: [0.5, 1.5], half_extents: [0.5, 0.5]}
  - {center: [2.5, 1.5], half_extents: [0.5, 0.5]}
cylinders: []
