site_name: eddy_drake
site_description: Contact-free manipulation of conductive, nonmagnetic objects with rotating magnetic dipole fields, as Drake systems.
repo_name: eddy_drake
docs_dir: docs
exclude_docs: |
  hooks/
  api.md
strict: true
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

hooks:
  - docs/hooks/site.py

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.arithmatex:
      generic: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: google
            heading_level: 2
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: false
            merge_init_into_class: true
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false

nav:
  - Home: index.md
  - Architecture: architecture.md
  - Getting started: getting-started.md
  - Scenarios:
      - scenarios/index.md
      - Reference: scenarios/reference.md
  - The station and Drake: station.md
  - Physics: physics.md
  - Control and identification: control.md
  - In orbit, the servicer: servicer.md
  - The rig and its safety: rig.md
  - Reliability: reliability.md
  - Sweeps and experiments: sweeps.md
  - Results:
      - Experiments: results/experiments.md
      - Benchmarks: results/benchmarks.md
  - Choices: choices.md
  - Limits: limits.md
  - API reference:
      - api/common.md
      - api/physics.md
      - api/rig.md
      - api/control.md
      - api/estimation.md
      - api/sensing.md
      - api/scenario.md
      - api/systems.md
      - api/diagrams.md
      - api/runs.md
      - api/cli.md
  - Changelog: changelog.md
