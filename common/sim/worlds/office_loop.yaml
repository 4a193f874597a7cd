# office_loop — the embedded default world (issue #5): the thesis's large indoor setting.
# A 16 m × 14 m floor, a 3 m wide corridor loop around a 10 m × 8 m central block, box pillars along
# the walls, round pillars in the corners, posters on every wall, two moving objects, and a robot
# that drives the loop anticlockwise twice (≈ 46 m per lap at 0.6 m/s: ≈ 77 s per lap).
#
# Every key is documented in common/sim/include/dvslam/sim/world.hpp (World) and in the README of
# tools/world; lengths in metres, angles in degrees, frames as ALGORITHMS.md §1 (W z-up, floor z = 0).
name: office_loop
description: "16 m x 14 m office floor, 3 m corridor loop around a central block (default world)"
seed: 5
height: 2.8                      # floor to ceiling (m)

# Outer walls (a simple polygon, walls face inward) and solid floor-to-ceiling blocks (walls face out).
boundary: [[0, 0], [16, 0], [16, 14], [0, 14]]
blocks:
  - name: central_block
    polygon: [[3, 3], [13, 3], [13, 11], [3, 11]]

pillars:
  # 0.4 m box pillars standing against the outer walls every 4 m
  - {at: [4, 0.2], shape: box, size: [0.4, 0.4]}
  - {at: [8, 0.2], shape: box, size: [0.4, 0.4]}
  - {at: [12, 0.2], shape: box, size: [0.4, 0.4]}
  - {at: [4, 13.8], shape: box, size: [0.4, 0.4]}
  - {at: [8, 13.8], shape: box, size: [0.4, 0.4]}
  - {at: [12, 13.8], shape: box, size: [0.4, 0.4]}
  - {at: [0.2, 5], shape: box, size: [0.4, 0.4]}
  - {at: [0.2, 9], shape: box, size: [0.4, 0.4]}
  - {at: [15.8, 5], shape: box, size: [0.4, 0.4]}
  - {at: [15.8, 9], shape: box, size: [0.4, 0.4]}
  # shallow pilasters on the central block's short sides
  - {at: [2.85, 7], shape: box, size: [0.3, 0.6]}
  - {at: [13.15, 7], shape: box, size: [0.3, 0.6]}
  # round pillars in the four outer corners
  - {at: [0.8, 0.8], shape: cylinder, radius: 0.3}
  - {at: [15.2, 0.8], shape: cylinder, radius: 0.3}
  - {at: [15.2, 13.2], shape: cylinder, radius: 0.3}
  - {at: [0.8, 13.2], shape: cylinder, radius: 0.3}

posters:
  spacing: 2.0                   # one poster per 2 m of wall (seeded positions and sizes)
  width: [0.5, 0.9]
  height: [0.4, 0.7]
  bottom: [0.35, 0.8]            # height of the lower edge above the floor
  min_face: 1.0                  # faces shorter than this get no poster

textures:
  wall: {style: dead_leaves, texels_per_metre: 160, mean: 140, contrast: 1.0, min_size: 0.012, max_size: 0.25, coverage: 1.5, variation: 0.45}
  floor: {style: dead_leaves, texels_per_metre: 100, mean: 110, contrast: 0.85, min_size: 0.015, max_size: 0.3, coverage: 1.5, variation: 0.4}
  ceiling: {style: dead_leaves, texels_per_metre: 64, mean: 170, contrast: 0.6, min_size: 0.03, max_size: 0.4, coverage: 1.0}
  pillar: {style: dead_leaves, texels_per_metre: 160, mean: 120, contrast: 1.1, min_size: 0.012, max_size: 0.15, coverage: 1.5}
  object: {style: dead_leaves, texels_per_metre: 160, mean: 90, contrast: 1.2, min_size: 0.012, max_size: 0.12, coverage: 1.5}

# Moving objects walk along the corridors beside the robot's route (for moving-object rejection).
# Disable them with `enabled: false`, `dvslam-world ... --no-moving-objects` or
# WorldOverrides::moving_objects / RenderOptions::moving_objects.
moving_objects:
  enabled: true
  objects:
    - {name: cart, shape: box, size: [0.6, 0.45, 1.1], path: [[4.5, 0.75], [11.5, 0.75]], speed: 0.45}
    - {name: person, shape: cylinder, radius: 0.22, height: 1.7, path: [[12, 11.6], [4, 11.6]], speed: 0.6, phase: 3.0}

trajectory:
  corners: [[1.5, 1.5], [14.5, 1.5], [14.5, 12.5], [1.5, 12.5]]   # anticlockwise, 1.5 m from the walls
  corner_radius: 1.2
  laps: 2
  speed: 0.6                     # cruise speed (m/s)
  ramp: 2.0                      # smooth start and stop (s)
  min_clearance: 0.5             # loading fails if the route passes closer to a wall or pillar

camera:
  width: 640
  height: 480
  fx: 450                        # px (fy defaults to fx; cx, cy default to the image centre)
  baseline: 0.12                 # m, right camera at +baseline along the camera's x (to the right)
  mount_height: 0.5              # m above the floor (centre of the rig)
  mount_forward: 0.1             # m ahead of the robot's origin (mount_lateral: m to the left, default 0)
  pitch_deg: 0                   # positive tilts the camera up (also yaw_deg: left, roll_deg: about the axis)
  rate_hz: 10

odometry:
  rate_hz: 100
  sigma_v: 0.01                  # m/s
  sigma_w: 0.005                 # rad/s
  seed: 1
