# yaml-language-server: $schema=../mimika.schema.json
# Neutral -> happiness -> surprise -> neutral with a slow turntable, plus a blend of
# the two (a delighted surprise) on the way; previews, contact sheet and labels.
extends: ../base.yaml
job: blend
expression:
  poses:
    happy: {emotion: happiness}
    delighted: {emotion: happiness, blend: {with: surprise, weight: 0.5}}
    surprised: {emotion: surprise}
  keyframes:
    - {time: 0.0, pose: neutral, curve: smoothstep}
    - {time: 0.8, pose: happy, curve: cubic}
    - {time: 1.4, pose: delighted, curve: cubic}
    - {time: 2.0, pose: surprised, curve: smoothstep}
    - {time: 2.8, pose: neutral}
timeline: {fps: 10, frames: 29}
camera: {turntable: 40, yaw: -20}
render: {resolution: [384, 384]}
