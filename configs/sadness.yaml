# yaml-language-server: $schema=mimika.schema.json
# Sadness (seed table 1.2: AU 1, 4, 15, 23): inner brows up, corners down.
# Neutral -> apex -> neutral over 24 frames; the apex is held for 0.3 s.
extends: base.yaml
job: sadness
expression:
  mapping: thesis
  poses:
    apex: {emotion: sadness}
  keyframes:
    - {time: 0.0, pose: neutral, curve: smoothstep}
    - {time: 1.0, pose: apex, curve: linear}
    - {time: 1.3, pose: apex, curve: smoothstep}
    - {time: 2.3, pose: neutral}
