# yaml-language-server: $schema=mimika.schema.json
# Shared by the job configs: the head, the seed's five zones, the default muscles,
# camera and render settings. A job says `extends: base.yaml` and adds its expression.
# Head-space metres (pipeline/conventions.py: +Y up, +Z out of the face, +X the
# subject's left).
head:
  asset: ../assets/head
zones:
  brow_left: {shape: rectangle, x: [0.010, 0.058], up: [0.010, 0.034], depth: [0.065, 0.105]}
  brow_right: {shape: rectangle, x: [-0.058, -0.010], up: [0.010, 0.034], depth: [0.065, 0.105]}
  brow_inner: {shape: rectangle, x: [-0.011, 0.011], up: [0.006, 0.030], depth: [0.085, 0.105]}
  # Root A first: vertices move away from A (eq. 1.12), so A sits below and inside
  # the corner and the corner is drawn up and out, toward the ear.
  mouth_corner_left:
    {shape: triangle, points: [[0.004, -0.076], [0.046, -0.042], [0.048, -0.082]], depth: [0.07, 0.11]}
  mouth_corner_right:
    {shape: triangle, points: [[-0.004, -0.076], [-0.046, -0.042], [-0.048, -0.082]], depth: [0.07, 0.11]}
mechanisms: {defaults: true}
timeline: {fps: 10, frames: 24}
camera: {fov: 22, distance: 0.62, target: [0.0, -0.02, 0.03]}
render: {resolution: [512, 512], spp: 16, lighting: three-point}
