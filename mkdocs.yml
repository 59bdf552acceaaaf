# The documentation site: pip install -e '.[docs]' && mkdocs serve (CI: mkdocs build --strict)
site_name: swarmcomm
site_description: Learning swarm behaviours with deep RL over local communication protocols
docs_dir: docs
exclude_docs: |
  hooks.py
  tutorials/examples/
hooks:
  - docs/hooks.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      toggle: {icon: material/brightness-4, name: Light mode}

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc: {permalink: true}
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [platform]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - The swarm: concepts/swarm.md
      - Training: concepts/training.md
      - Networks and the update: concepts/networks.md
      - Mean embeddings: concepts/mean-embeddings.md
      - Sweeps and run keys: concepts/sweeps.md
      - The store and archives: concepts/store.md
  - Tutorials:
      - tutorials/index.md
      - A task: tutorials/task.md
      - A protocol: tutorials/protocol.md
      - A network: tutorials/network.md
      - A sweep: tutorials/sweep.md
      - A report: tutorials/report.md
  - Guides:
      - Reproducing the paper: guides/reproduction.md
      - Tuning: guides/tuning.md
      - Dashboard and figures: guides/dashboard.md
      - Docker and podman: guides/containers.md
      - Cluster: guides/cluster.md
      - GPU: guides/gpu.md
  - Reference:
      - The platform command: reference/cli.md
      - Python API:
          - reference/api/index.md
          - The environment: reference/api/env.md
          - Tasks, protocols, networks: reference/api/extending.md
          - Training and sweeps: reference/api/training.md
          - Analysis and reports: reference/api/analysis.md
      - Source layout: reference/layout.md
      - Performance: performance.md
  - Results:
      - REPRODUCTION.md: REPRODUCTION.md
      - How we read the paper: paper.md
      - How we read the follow-up: follow-up.md
      - The link task: reproduction/link-task.md
      - Mean embeddings: reproduction/mean-embeddings.md
      - Rechecks: reproduction/rechecks.md
