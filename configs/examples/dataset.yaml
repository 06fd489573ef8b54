# yaml-language-server: $schema=../mimika.schema.json
# A small labelled data set: 24 faces sampled from seed 1, each one image with labels,
# landmarks and a semantic segmentation (README "Data sets"). Same seed, same data set.
extends: ../base.yaml
job: dataset
dataset:
  samples: 24
  seed: 1
  identities: 8                 # identity seeds 0..7; the split is by identity
  people:                       # who the 8 are (identity.from_seed); every key optional
    female: 0.5                 # share of women
    age: {bins: [[18, 30, 2], [30, 50, 2], [50, 80, 1]]}   # [lo, hi, weight] years; or [lo, hi]
    ancestry: {african: 1, asian: 1, caucasian: 1}         # odds of each being dominant
  mapping: thesis
  emotions: {neutral: 1, happiness: 1, sadness: 1, surprise: 1, fear: 1, anger: 1, disgust: 1, contempt: 1}
  presets:                      # the emotion configs' apex poses, so the labels read as they do
    happiness: {aus: {"10": 0.4, "25": 1.0, "26": 0.15}}   # configs/happiness.yaml: the open smile
    sadness: {aus: {"41": 0.35}}                           # configs/sadness.yaml: lids lowered
    anger: {mapping: emfacs, aus: {"9": 0.4}}              # configs/anger.yaml
  intensity: [0.4, 1.0]
  au_jitter: 0.15
  au_dropout: 0.1
  head: {yaw: [-20, 20], pitch: [-10, 10], roll: [-6, 6]}
  gaze: {yaw: [-12, 12], pitch: [-8, 8]}
  camera: {distance: [0.55, 0.75], yaw: [-25, 25], pitch: [-8, 8]}
  lighting: {presets: [three-point, studio, environment], rotation: [-45, 45]}
  modes: [textured]
  val_fraction: 0.25
  segmentation: true
render: {resolution: [256, 256], spp: 16}
outputs: {kinds: [jpg, exr, sheet]}
