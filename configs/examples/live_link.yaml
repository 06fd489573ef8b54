# yaml-language-server: $schema=../mimika.schema.json
# An iPhone take from Epic's Live Link Face app drives the face: its 52 ARKit blendshapes
# become AUs (pipeline/motion/arkit.py's table), its head rotation AUs 51-56, and the 60 fps
# timecode is resampled to this job's 12 fps. The take (2 s) smiles, opens the jaw a
# little, turns the head, blinks at 1.3 s and looks to the subject's left.
extends: ../base.yaml
job: live_link
expression:
  from: ../../tests/data/live_link_face.csv
  options: {head_pose: true}     # source_fps: 60 is the app's default timecode rate
timeline: {fps: 12, frames: 25}
