# yaml-language-server: $schema=../mimika.schema.json
# A neutral face that lives (pipeline/motion/life.py): spontaneous blinks (~17 a minute,
# 100-400 ms), gaze shifts with micro-saccades, a small head sway and a breathing
# rhythm in the jaw. Deterministic by seed; set a part to false to switch it off.
# `life` goes on top of any expression (keyframes, envelopes or `from:`).
extends: ../base.yaml
job: living_neutral
expression:
  life: {blink: true, gaze: true, sway: true, breathing: true, seed: 3}
timeline: {fps: 12, frames: 48}  # 4 s: two blinks with seed 3 (0.25 s and 2.8 s)
