# The documentation site: .venv/bin/mkdocs serve (or build). tests/test_docs.py builds it
# with --strict, so a broken link, a missing anchor or a page outside the nav fails.
site_name: Mimika
site_description: Declarative batch renderer of human facial expressions
docs_dir: docs
# The image scripts live beside their images; they are not pages.
exclude_docs: |
  *.py
hooks:
  - docs/gen_config_reference.py  # adds config.md, generated from the JSON Schema

theme:
  name: material
  font: false  # system fonts: the pages load nothing from Google
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      toggle: {icon: material/brightness-4, name: Light mode}

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

nav:
  - Overview: index.md
  - Install: install.md
  - Usage: usage.md
  - How-to:
      - Emotions and Action Units: emotions.md
      - The FACS catalogue: facs.md
      - Sequences and imports: sequences.md
      - Live authoring: live.md
      - Data sets: datasets.md
      - Identities: identities.md
      - Hair: hair.md
      - Shards and Ray: shards.md
      - Python, PyTorch and exports: python.md
  - Reference:
      - Config: config.md
      - Outputs: outputs.md
      - Architecture: architecture.md
      - Deformation: deformation.md
      - Performance: performance.md
