# yaml-language-server: $schema=../mimika.schema.json
# Action Units only, no emotion preset: a brow flash (AU 1+2) and a jaw drop (AU 26)
# at FACS letter intensities (A 0.1, B 0.25, C 0.5, D 0.75, E 1.0).
extends: ../base.yaml
job: au_only
expression:
  poses:
    flash: {aus: {1: D, 2: D, 5: C}}
    open: {aus: {1: B, 25: E, 26: C}}
  keyframes:
    - {time: 0.0, pose: neutral, curve: smoothstep}
    - {time: 0.8, pose: flash, curve: cubic}
    - {time: 1.5, pose: open, curve: cubic}
    - {time: 2.3, pose: neutral}
