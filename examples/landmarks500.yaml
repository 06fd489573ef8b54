# yaml-language-server: $schema=../configs/mimika.schema.json
# 500 small faces for examples/train_landmarks.py: 40 people, 8 of them held out for
# validation (the split is by identity). Images and labels only, 48x48 at 1 spp, one
# lighting preset, so that a 2-core CPU renders it in well under an hour.
extends: ../configs/examples/dataset.yaml
job: landmarks500
dataset:
  samples: 500
  seed: 7
  identities: 40
  lighting: {presets: [studio], rotation: [-45, 45]}
  val_fraction: 0.2
  segmentation: false
render: {resolution: [48, 48], spp: 1}
outputs: {kinds: [jpg]}
