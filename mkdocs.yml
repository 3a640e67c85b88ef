# The documentation site: `mkdocs build --strict` (CI runs it; `pip install '.[docs]'`).
# The gallery pages are made at build time by docs/hooks/gallery.py from the scripts in
# examples/ (run, their printed output and figures shown); the API reference is generated
# from the docstrings (docs/hooks/core_docstrings.py gives the compiled core's classes theirs).
site_name: smpc_rs
site_description: Sliding-mode predictive control (SMPC) for discrete-time nonlinear SISO systems with internal dynamics, with a Rust core
repo_name: smpc_rs
docs_dir: docs
exclude_docs: |
  hooks/
  *.py
  s3/*.md
  s3/*.json

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.suggest

hooks:
  - docs/hooks/gallery.py
  - docs/hooks/cli_help.py

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      # --8<-- "benchmarks/RESULTS.md" and "CHANGELOG.md": the files themselves, not copies.
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            # No inspection: the hooks import smpc_rs, and griffe inspects an imported module
            # instead of reading its stub (the compiled classes would lose their signatures).
            allow_inspection: false
            docstring_style: numpy
            extensions:
              - docs/hooks/core_docstrings.py:CoreDocstrings
            filters: ["!^_"]
            members_order: source
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            show_root_heading: true
            show_root_full_path: false
            show_source: false
            heading_level: 2

nav:
  - Home: index.md
  - Getting started: getting_started.md
  - Guides:
      - Your model as you write it: guides/your_model.md
      - Plants in normal form: guides/normal_form.md
      - The step API (your own loop): guides/step_api.md
      - Monte Carlo and sweeps: guides/monte_carlo.md
      - Real actuators (rate limits, horizon law): guides/actuators.md
      - Offset-free tracking: guides/offset_free.md
      - Real sensors (estimation): guides/real_sensors.md
      - Distributed runs: guides/distributed.md
      - Choosing the parameters: guides/tuning.md
      - Checking the paper: guides/theory_checks.md
      - Conventions, errors and guarantees: guides/conventions.md
  - Examples gallery:
      - gallery/index.md
      - gallery/course_change.md
      - gallery/own_loop.md
      - gallery/monte_carlo_gain.md
      - gallery/robustness_study.md
      - gallery/rate_limited_rudder.md
      - gallery/chattering.md
      - gallery/pendulum.md
  - API reference:
      - Controllers and runs: reference/core.md
      - Plants: reference/models.md
      - Disturbances and uncertainty: reference/disturbance.md
      - Theory (analysis): reference/analysis.md
      - State estimation: reference/estimation.md
      - Tuning: reference/tuning.md
      - Distributed: reference/distributed.md
      - Exceptions: reference/exceptions.md
      - Command line: reference/cli.md
  - Theory: theory.md
  - Reliability: reliability.md
  - Architecture: architecture.md
  - Benchmarks: benchmarks.md
  - Changelog: changelog.md
