site_name: jaxscale
site_description: Online trajectory scaling for robot manipulators, in JAX
docs_dir: docs
exclude_docs: |
  _ext/
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.betterem:
      smart_enable: all

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

plugins:
  - search
  - autorefs
  - mkdocstrings:
      handlers:
        python:
          options:
            extensions:
              - docs/_ext/roles.py:CrossRefRoles
            docstring_style: google
            docstring_options:
              warn_missing_types: false
            show_root_heading: true
            show_root_full_path: false
            show_source: false
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: false
            separate_signature: true
            merge_init_into_class: true
            show_if_no_docstring: true
            heading_level: 2

nav:
  - Home: index.md
  - Getting started: getting_started.md
  - User guide:
      - Online stepping: guide/online.md
      - Batches and sharding: guide/batches.md
      - Your robot, torque and torque-rate limits: guide/robots.md
      - Operational space: guide/operational_space.md
      - Closed loop: guide/closed_loop.md
      - Monte-Carlo studies and tuning: guide/studies.md
      - The command line: guide/cli.md
      - Problem files: guide/problem_format.md
      - Errors and diagnostics: guide/errors.md
  - Theory:
      - Formulation: theory/formulation.md
      - The scaling filter: theory/filter.md
      - The bounds estimator: theory/bounds.md
      - Dynamics: theory/dynamics.md
      - Operational space: theory/operational_space.md
  - Examples: examples.md
  - Performance: performance.md
  - Paper reproduction: demo/report.md
  - Known limitations: limitations.md
  - API reference:
      - Overview: api/index.md
      - jaxscale: api/jaxscale.md
      - timelaw: api/timelaw.md
      - path: api/path.md
      - dynamics: api/dynamics.md
      - bounds: api/bounds.md
      - filter: api/filter.md
      - scaler: api/scaler.md
      - closedloop: api/closedloop.md
      - checks: api/checks.md
      - studies: api/studies.md
      - paper: api/paper.md
      - cli: api/cli.md
      - testing: api/testing.md
  - Developers:
      - Architecture: dev/architecture.md
