# yaml-language-server: $schema=../mimika.schema.json
# The seed's own model: no muscles, only its five zones (base.yaml) with contraction
# factors, as its keys Q/A ... T/G set them. On a head without muscles the AUs drive the
# zones that stand in for them (AU 1 brow_inner, AU 2 brow_*, AU 12 mouth_corner_*).
extends: ../base.yaml
job: seed_zones
mechanisms: {defaults: false}
expression:
  poses:
    brows_up: {channels: {brow_left: 0.3, brow_right: 0.3, brow_inner: 0.3}}
    smile: {aus: {12: 1.0, 1: 0.3}}
  keyframes:
    - {time: 0.0, pose: neutral, curve: quadratic}   # seed eq. 1.3
    - {time: 0.8, pose: brows_up, curve: linear}     # seed eq. 1.1
    - {time: 1.6, pose: smile, curve: linear}
    - {time: 2.3, pose: neutral}
