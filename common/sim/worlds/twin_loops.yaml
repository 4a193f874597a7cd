# twin_loops — the alternative built-in world: a long 28 m × 10 m building with two blocks and a
# 5 m hall between them, driven as a figure-eight (the east loop anticlockwise, the west loop
# clockwise, crossing the hall diagonally twice per lap: ≈ 70 m per lap at 0.7 m/s: ≈ 100 s).
name: twin_loops
description: "28 m x 10 m corridor building with two loops, driven as a figure-eight"
seed: 11
height: 3.0

boundary: [[0, 0], [28, 0], [28, 10], [0, 10]]
blocks:
  - name: west_block
    polygon: [[3, 3], [11.5, 3], [11.5, 7], [3, 7]]
  - name: east_block
    polygon: [[16.5, 3], [25, 3], [25, 7], [16.5, 7]]

pillars:
  - {at: [5, 0.2], shape: box, size: [0.4, 0.4]}
  - {at: [9, 0.2], shape: box, size: [0.4, 0.4]}
  - {at: [19, 0.2], shape: box, size: [0.4, 0.4]}
  - {at: [23, 0.2], shape: box, size: [0.4, 0.4]}
  - {at: [5, 9.8], shape: box, size: [0.4, 0.4]}
  - {at: [9, 9.8], shape: box, size: [0.4, 0.4]}
  - {at: [19, 9.8], shape: box, size: [0.4, 0.4]}
  - {at: [23, 9.8], shape: box, size: [0.4, 0.4]}
  - {at: [14, 0.5], shape: cylinder, radius: 0.3}
  - {at: [14, 9.5], shape: cylinder, radius: 0.3}
  - {at: [0.6, 5], shape: cylinder, radius: 0.2}
  - {at: [27.4, 5], shape: cylinder, radius: 0.2}

posters:
  spacing: 2.0
  width: [0.5, 0.9]
  height: [0.4, 0.7]
  bottom: [0.35, 0.8]
  min_face: 1.0

textures:
  wall: {style: dead_leaves, texels_per_metre: 160, mean: 135, contrast: 1.0, min_size: 0.012, max_size: 0.25, coverage: 1.5, variation: 0.45}
  floor: {style: dead_leaves, texels_per_metre: 100, mean: 100, contrast: 0.85, min_size: 0.015, max_size: 0.3, coverage: 1.5, variation: 0.4}
  ceiling: {style: dead_leaves, texels_per_metre: 64, mean: 175, contrast: 0.6, min_size: 0.03, max_size: 0.4, coverage: 1.0}
  pillar: {style: dead_leaves, texels_per_metre: 160, mean: 115, contrast: 1.1, min_size: 0.012, max_size: 0.15, coverage: 1.5}
  object: {style: dead_leaves, texels_per_metre: 160, mean: 95, contrast: 1.2, min_size: 0.012, max_size: 0.12, coverage: 1.5}

moving_objects:
  enabled: true
  objects:
    - {name: trolley, shape: box, size: [0.6, 0.5, 1.2], path: [[4, 7.75], [10.5, 7.75]], speed: 0.5}
    - {name: walker, shape: cylinder, radius: 0.22, height: 1.7, path: [[18, 0.8], [24, 0.8]], speed: 0.7, phase: 2.0}

trajectory:
  # figure-eight: east loop anticlockwise, diagonal through the hall, west loop clockwise, diagonal back
  corners: [[16.5, 1.5], [26.5, 1.5], [26.5, 8.5], [16.5, 8.5], [11.5, 1.5], [1.5, 1.5], [1.5, 8.5], [11.5, 8.5]]
  corner_radius: 1.0
  laps: 2
  speed: 0.7
  ramp: 2.0
  min_clearance: 0.5

camera:
  width: 640
  height: 480
  fx: 450
  baseline: 0.12
  mount_height: 0.5
  mount_forward: 0.1
  pitch_deg: 0
  rate_hz: 10

odometry:
  rate_hz: 100
  sigma_v: 0.01
  sigma_w: 0.005
  seed: 1
