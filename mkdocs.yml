site_name: pointing-stack
site_description: A lab arm that learns to point the way an infant does (Chao et al., 2014)
docs_dir: docs
# The screenshot's tooling and the layouts' sources live beside the pages but are not pages.
exclude_docs: |
  foxglove-shot/
  *.json
  *.toml
hooks:
  - tools/mkdocs_hooks.py
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
# Each list is one part of the site; a new page is one line in the list it belongs to.
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Your arm:
      - Step by step: your-arm.md
      - The calibration wizard: calibration.md
      - Dynamixel X-series models: dynamixel-models.md
      - Feetech STS servos: feetech.md
      - CiA 402 drives and their vendors' files: cia402-drives.md
  - Using it:
      - Reading the results: results.md
      - Glossary: glossary.md
      - Recording, replay and live view: recording.md
      - Sweeps and clusters: sweeps.md
      - Learning on every seed: learning-results.md
  - Reference:
      - Configuration: reference/config.md
      - Command line: reference/cli.md
      - Python API: reference/api.md
  - Inside:
      - Architecture and the paper: ARCHITECTURE.md
      - Benchmarks: benchmarks.md
      - Side by side: side-by-side.md
      - Changelog: changelog.md
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
