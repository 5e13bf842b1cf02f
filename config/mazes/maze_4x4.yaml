# SPDX-License-Identifier: Apache-2.0
# The 4x4 maze (Hohenfeld et al. 2024; paper section 3). Units: m, rad; 1 m cells.
# Walls 0.04 m thick and 0.6 m high are added just outside [0, size]^2 by the simulator.
name: '4x4'
size: 4
start: {xy: [0.5, 0.5], yaw_rad: 0.0}
goal: {xy: [3.5, 3.5], radius_m: 0.4}
# Boxes: centre and half-extents in x, y (half-height is always 0.3 m).
boxes:
  - {center: [0.75, 1.0], half_extents: [0.75, 0.1]}
  - {center: [1.0, 3.5], half_extents: [1.0, 0.5]}
  - {center: [3.5, 0.5], half_extents: [0.5, 0.5]}
# Cylinders: centre and radius (height 0.6 m), real cylinders (not spheres).
cylinders:
  - {center: [1.8, 2.0], radius_m: 0.2}
  - {center: [3.0, 2.0], radius_m: 0.2}
