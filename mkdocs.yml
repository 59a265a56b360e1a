# The documentation site: `pip install -e '.[docs]' && mkdocs build --strict` (README).
# mkdocs-gallery executes every examples/plot_*.py at build time, so an example that
# drifts from the API fails the build (docs/contributing.md).
site_name: cablecap
site_description: Motion capability of cable-driven robots - available acceleration set, SEACM, MCS, workspaces.
repo_name: cablecap
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - search.highlight
  palette:
    primary: indigo

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Your robot in five minutes: your-robot.md
  - Concepts: concepts.md
  - User guide: guide.md
  - Reproducing the paper: reproduction.md
  - Gallery: gallery/index.md
  - Command line: cli.md
  - Performance: performance.md
  - Contributing: contributing.md
  - API reference:
      - api/index.md
      - cablecap (package, errors): api/cablecap.md
      - model: api/model.md
      - shapes: api/shapes.md
      - robots: api/robots.md
      - modelfile: api/modelfile.md
      - caspr: api/caspr.md
      - wirex: api/wirex.md
      - joints: api/joints.md
      - multibody: api/multibody.md
      - kinematics: api/kinematics.md
      - interference: api/interference.md
      - stiffness: api/stiffness.md
      - sets: api/sets.md
      - bounds: api/bounds.md
      - metrics: api/metrics.md
      - registry: api/registry.md
      - controllable_speed: api/controllable_speed.md
      - braking: api/braking.md
      - grid: api/grid.md
      - workspace: api/workspace.md
      - store: api/store.md
      - paths: api/paths.md
      - simulation: api/simulation.md
      - tracking: api/tracking.md
      - tension_distribution: api/tension_distribution.md
      - timeopt: api/timeopt.md
      - motion: api/motion.md
      - design: api/design.md
      - validate: api/validate.md
      - plot: api/plot.md
      - report: api/report.md

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.snippets:
      # The README's commands and the commented TOML example are included, not copied.
      base_path: ["."]
      check_paths: true

extra_css:
  - stylesheets/extra.css

extra_javascript:
  - javascripts/mathjax.js
  # Served by the site itself (docs/hooks/mathjax.py), not a CDN: formulas render offline.
  - javascripts/mathjax/tex-mml-chtml.js

hooks:
  - docs/hooks/cli_reference.py
  - docs/hooks/mathjax.py

plugins:
  - search
  - gallery:
      examples_dirs: examples
      gallery_dirs: docs/gallery
      filename_pattern: /plot_
      # A failing example fails the build, never a page with a traceback.
      abort_on_example_error: true
      download_all_examples: false
      # The file names are numbered in reading order.
      within_subsection_order: FileNameSortKey
      # Every build runs every example, changed or not: a changed library can break one.
      run_stale_examples: true
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - docs/hooks/griffe_docstrings.py:CablecapDocstrings
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 1
            members_order: source
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: true
            merge_init_into_class: true
            filters: ["!^_"]
