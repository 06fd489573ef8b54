# yaml-language-server: $schema=mimika.schema.json
# Disgust (seed prose: AU 4, squint, AU 9, asymmetric AU 10, AU 17): nose wrinkled, lip raised.
# Neutral -> apex -> neutral over 24 frames; the apex is held for 0.3 s.
extends: base.yaml
job: disgust
expression:
  mapping: thesis
  poses:
    apex: {emotion: disgust}
  keyframes:
    - {time: 0.0, pose: neutral, curve: smoothstep}
    - {time: 1.0, pose: apex, curve: linear}
    - {time: 1.3, pose: apex, curve: smoothstep}
    - {time: 2.3, pose: neutral}
