# yaml-language-server: $schema=mimika.schema.json
# Anger: brows down and drawn together, a glare, lips pressed (the seed's section 1.2.1).
# The seed's own set (table 1.2: AU 2, 4, 7, 9, 10, 20, 26, mapping `thesis`) cannot press
# the lips: its raised upper lip (10, 9) and stretched, dropped mouth (20, 26) make a
# snarl, and its outer brow raiser (2) works against the lowered brows. So this config
# takes EMFACS's anger (4 + 5 + 7 + 17 + 24), which shows the seed's description.
# Neutral -> apex -> neutral over 24 frames; the apex is held for 0.3 s.
extends: base.yaml
job: anger
expression:
  mapping: emfacs
  poses:
    # The seed's anger row has AU 9; at 0.4 it bunches the skin at the nose root and
    # deepens the furrows beside the nose, as the lowered, drawn-together brows do on a
    # glaring face. EMFACS's prototype has no 9, so the pose adds it.
    apex: {emotion: anger, aus: {"9": 0.4}}
  keyframes:
    - {time: 0.0, pose: neutral, curve: smoothstep}
    - {time: 1.0, pose: apex, curve: linear}
    - {time: 1.3, pose: apex, curve: smoothstep}
    - {time: 2.3, pose: neutral}
