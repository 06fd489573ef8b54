# yaml-language-server: $schema=mimika.schema.json
# Contempt: EMFACS's one-sided smirk (R12 + R14) with the eyes of the seed's contempt, lids
# partly closed and looking down (AU 41, 64); the thesis has no table row, see pipeline/motion/facs.py.
# Neutral -> apex -> neutral over 24 frames; the apex is held for 0.3 s.
extends: base.yaml
job: contempt
expression:
  mapping: thesis
  poses:
    apex: {emotion: contempt}
  keyframes:
    - {time: 0.0, pose: neutral, curve: smoothstep}
    - {time: 1.0, pose: apex, curve: linear}
    - {time: 1.3, pose: apex, curve: smoothstep}
    - {time: 2.3, pose: neutral}
