# The documentation site: `mkdocs build --strict` (a test runs it; broken links and anchors fail),
# `mkdocs serve` to read it locally. Needs the `docs` extra: pip install '.[docs]'.
site_name: mm_mujoco
site_description: Lyapunov-based control of a mobile manipulator, in an ideal ODE model and in MuJoCo physics
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo

extra_css:
  - stylesheets/extra.css

# Built offline: only the built-in search plugin (no social cards, no privacy downloads).
plugins:
  - search

# Generated at build time: the configuration reference (from the config loader) and the design
# page's module list (from the package's module docstrings).
hooks:
  - tools/gen_config_reference.py
  - tools/gen_module_map.py

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

# A new page: add its file under docs/ and one line here, in the section it belongs to.
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Using it:
      - Configuration: configuration.md
      - Outputs: outputs.md
      - How a run ends: outcomes.md
      - Videos: videos.md
      - Route guidance: guidance.md
      - Moving obstacles: moving_obstacles.md
      - The car model: car-model.md
      - Physics fidelity: fidelity.md
      - Batches: batches.md
      - Tuning: tune.md
      - The environment: environment.md
      - The viewer: viewer.md
  - Reference:
      - Speed: speed.md
      - Design: design.md
      - Paper notes: paper-notes.md
      - Development: development.md
