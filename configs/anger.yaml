# yaml-language-server: $schema=mimika.schema.json
# Anger (seed table 1.2: AU 2, 4, 7, 9, 10, 20, 26): brows down and in, lids tight, lip raised.
# Neutral -> apex -> neutral over 24 frames; the apex is held for 0.3 s.
extends: base.yaml
job: anger
expression:
  mapping: thesis
  poses:
    apex: {emotion: anger}
  keyframes:
    - {time: 0.0, pose: neutral, curve: smoothstep}
    - {time: 1.0, pose: apex, curve: linear}
    - {time: 1.3, pose: apex, curve: smoothstep}
    - {time: 2.3, pose: neutral}
