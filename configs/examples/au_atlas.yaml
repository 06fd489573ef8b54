# yaml-language-server: $schema=../mimika.schema.json
# The AU atlas: frame 1 neutral, then every Action Unit of the catalogue at apex, one
# per frame; contact_sheet.jpg is the labelled sheet (run-pipeline --list-aus lists them).
extends: ../base.yaml
job: au_atlas
expression:
  atlas: {intensity: 1.0}
render: {resolution: [256, 256]}
outputs: {kinds: [jpg, exr, sheet]}
