# yaml-language-server: $schema=../mimika.schema.json
# Unilateral Action Units: a one-sided smile (L12 + L6, the subject's left = image right)
# and a right wink (R46). L/R follow pipeline/conventions.py: L is +X.
extends: ../base.yaml
job: unilateral
expression:
  poses:
    smirk: {aus: {L12: E, L6: C, L14: B}}
    wink: {aus: {L12: E, L6: C, R46: E}}
  keyframes:
    - {time: 0.0, pose: neutral, curve: smoothstep}
    - {time: 0.9, pose: smirk, curve: smoothstep}
    - {time: 1.5, pose: wink, curve: smoothstep}
    - {time: 2.3, pose: neutral}
