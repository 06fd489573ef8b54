# Happiness (seed table 1.2: AU 1, 6, 12, 14), neutral -> apex -> neutral.
#
# The seed's five deformation zones (thesis 3.1.4) carry its contraction factors;
# the default muscles, jaw and eyelids carry the FACS preset on top. Head-space
# metres (pipeline/conventions.py: +Y up, +Z out of the face, +X the subject's left).
job: happiness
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
expression:
  mapping: thesis
  poses:
    smile:
      emotion: happiness
      channels: {mouth_corner_left: 0.1, mouth_corner_right: 0.1, brow_inner: 0.05}
  keyframes:
    - {time: 0.0, pose: neutral, curve: quadratic}   # seed eq. 1.3: slow start
    - {time: 1.0, pose: smile, curve: linear}        # hold the apex
    - {time: 1.3, pose: smile, curve: linear}        # seed eq. 1.1/1.2: relax at an even rate
    - {time: 2.3, pose: neutral}
timeline: {fps: 10, frames: 24}
camera: {fov: 22, distance: 0.62, target: [0.0, -0.02, 0.03]}
render: {resolution: [512, 512], spp: 16, lighting: three-point}
