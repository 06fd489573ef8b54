# yaml-language-server: $schema=mimika.schema.json
# Surprise (seed table 1.2: AU 1, 2, 5, 15, 16, 20, 26): brows up, lids wide, jaw dropped.
# Neutral -> apex -> neutral over 24 frames; the apex is held for 0.3 s.
extends: base.yaml
job: surprise
expression:
  mapping: thesis
  poses:
    apex: {emotion: surprise}
  keyframes:
    - {time: 0.0, pose: neutral, curve: smoothstep}
    - {time: 1.0, pose: apex, curve: linear}
    - {time: 1.3, pose: apex, curve: smoothstep}
    - {time: 2.3, pose: neutral}
