# yaml-language-server: $schema=mimika.schema.json
# Sadness (seed table 1.2: AU 1, 4, 15, 23): inner brows up, corners down, lids lowered.
# Neutral -> apex -> neutral over 24 frames; the apex is held for 0.3 s.
extends: base.yaml
job: sadness
expression:
  mapping: thesis
  poses:
    # The seed's section 1.2: "the eyes are slightly closed, because the tissue above the
    # lids presses them down". Table 1.2's set has no AU that lowers the lids, and its AU 1
    # raises them with the inner brows (aperture +10 % of neutral), so the pose adds the
    # lid droop (41): at 0.35 the lids cover the iris' top as the brows' skin gathers over
    # them.
    apex: {emotion: sadness, aus: {"41": 0.35}}
  keyframes:
    - {time: 0.0, pose: neutral, curve: smoothstep}
    - {time: 1.0, pose: apex, curve: linear}
    - {time: 1.3, pose: apex, curve: smoothstep}
    - {time: 2.3, pose: neutral}
