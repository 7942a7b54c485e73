# The docs site: mkdocs serve (http://127.0.0.1:8000), mkdocs build --strict (into site/).
site_name: fleet
site_description: Vision-based distributed formation control of unicycle robots over Eclipse Zenoh, recorded to MCAP
docs_dir: docs
strict: true
theme:
  name: material
  features: [navigation.sections, navigation.top, content.code.copy, search.highlight]
plugins:
  - search
  - gen-files:
      scripts: [scripts/docs_reference.py]
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: info
    unrecognized_links: warn
nav:
  - Home: index.md
  - Guides:
      - Writing an experiment: guides/experiments.md
      - Your own law: laws.md
      - Safety: guides/safety.md
      - Real robots (ROS 2): guides/real-robots.md
      - Sweeps: guides/sweeps.md
      - Deploying on a LAN: guides/lan.md
      - Security model: guides/security.md
      - Reading a recording: guides/recordings.md
      - Foxglove: guides/foxglove.md
      - Tests and benchmarks: guides/testing.md
  - Design:
      - The design contract: design.md
      - Details of the contract: guides/contract-details.md
      - Safety, in depth: safety.md
      - ROS 2, in depth: ros2.md
      - Sensing graphs: sensing.md
      - Sweep results: sweeps.md
      - The paper's claims: paper-notes.md
      - The paper reproduced: paper/table.md
      - The criterion, measured: criterion/bench-criterion.md
  - Reference:
      - Configuration: reference/config.md
      - API: reference/api.md
  - Benchmarks: benchmarks.md
