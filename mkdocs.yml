site_name: slosh_pin
site_description: Nutation growth of spinning spacecraft with propellant slosh, on Pinocchio
docs_dir: docs
# `mkdocs build --strict` (what .ci/run does) writes here; ignored by git
site_dir: .site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - URDF convention: urdf.md
  - How it works: how-it-works.md
  - Validation: validation.md
  - Spin stability: stability.md
  - Performance: performance.md
  - Studies at scale: studies.md
  - Command line: cli.md
  - Bad input and hardening: hardening.md
  - API reference: api.md
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
