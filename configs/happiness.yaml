# yaml-language-server: $schema=mimika.schema.json
# Happiness (seed table 1.2: AU 1, 6, 12, 14), neutral -> apex -> neutral.
# The FACS preset drives the default muscles; the seed's own zone model is shown on its
# own in examples/seed_zones.yaml.
extends: base.yaml
job: happiness
expression:
  mapping: thesis
  poses:
    # The seed's section 1.2: "the mouth wide open, corners toward the ears ... the upper
    # lip straight over the bared upper teeth". Table 1.2's set (1, 6, 12, 14) has no AU
    # that parts the lips or bares the teeth, so the pose adds lips apart (25) over a
    # slightly dropped jaw, and the upper lip raised (10) off the upper teeth: with the
    # jaw alone (26 at 0.3, no 10) the opening was a dark slit over the lower teeth.
    smile: {emotion: happiness, aus: {"10": 0.4, "25": 1.0, "26": 0.15}}
  keyframes:
    - {time: 0.0, pose: neutral, curve: quadratic}   # seed eq. 1.3: slow start
    - {time: 1.0, pose: smile, curve: linear}        # hold the apex
    - {time: 1.3, pose: smile, curve: linear}        # seed eq. 1.1/1.2: relax at an even rate
    - {time: 2.3, pose: neutral}
