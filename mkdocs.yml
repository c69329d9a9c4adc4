site_name: hazard-search
site_description: Multi-robot target search with hazards (Dames et al., CDC 2012) as a PettingZoo env
repo_name: hazard-search
docs_dir: docs
site_dir: site
strict: true
hooks:
  - tools/mkdocs_roles.py
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The environment: environment.md
  - Command line: cli.md
  - Scenarios: scenarios.md
  - Examples: examples.md
  - The method: method.md
  - Design: design.md
  - Results: results.md
  - Leaderboard: leaderboard.md
  - Limits: limits.md
  - Security: security.md
  - Other libraries and clusters: integrations.md
  - Learned policies:
      - PPO: ppo.md
      - Imitation of the reference: learned.md
  - The batched simulator: vector.md
  - Development: development.md
  - API reference:
      - The environment: reference/env.md
      - The configuration: reference/config.md
      - The batched simulator: reference/vector.md
      - Beliefs: reference/beliefs.md
      - Scenarios: reference/scenarios.md
      - Policies and the registry: reference/agents.md
  - Research note (factored information): notes/factored-information.md
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
