# yaml-language-server: $schema=../mimika.schema.json
# The example data set with strand hair, brows and beards drawn by sex (docs/hair.md).
# A groomed sample renders about five times slower than a bald one.
extends: dataset.yaml
job: dataset_hair
dataset:
  people:
    hair:                       # strand scalp styles by sex, style: odds (none: bald)
      female: {bob: 2, shoulder_straight: 2, long_straight: 1, long_wavy: 2, curly_long: 1, afro: 1, ponytail: 2, side_part: 1}
      male: {none: 1, buzz: 2, crew_cut: 3, side_part: 2, quiff: 1, curly_short: 2, afro: 1}
    beard: {none: 4, stubble: 3, moustache: 1, goatee: 1, full_beard: 1}   # men's facial hair
    brows: strands
