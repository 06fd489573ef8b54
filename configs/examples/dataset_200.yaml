# yaml-language-server: $schema=../mimika.schema.json
# Issue 14's "done when": 200 labelled faces (40 identities, sampled AUs, segmentation) at
# 128x128, small enough for two local Ray workers on 2 cores (README "Shards and Ray"):
#   run-pipeline configs/examples/dataset_200.yaml --executor ray --workers 2 --worker-cpus 1
extends: dataset.yaml
job: dataset_200
dataset:
  samples: 200
  identities: 40
render: {resolution: [128, 128], spp: 4}
