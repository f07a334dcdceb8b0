# The documentation site: `pip install '.[docs]'`, then `mkdocs serve` (live, http://127.0.0.1:8000)
# or `mkdocs build --strict` (into site/). Every reference in it is generated from the code at
# build time (docs/gen/): the commands from drillmc's argument parser, the configuration from its
# declarations, the API from the docstrings, the figures from seeded small runs.
site_name: drillmc
site_description: Monte Carlo ensembles of drill-string stick-slip vibration through a rock-layer transition
strict: true
exclude_docs: |
  gen/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - content.code.copy
    - search.suggest
  palette:
    - scheme: default
      primary: blue grey

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true

hooks:
  - docs/gen/hooks.py

plugins:
  - search
  - gen-files:
      scripts:
        - docs/gen/pages.py
        - docs/gen/figures.py
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            heading_level: 2

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - The paper's model and its numerics: concepts/model.md
      - The models of the layer: concepts/models.md
      - Crash safety and immutable results: concepts/safety.md
  - How-to:
      - Studies (maps, Sobol, large runs): how-to/studies.md
      - Calibrate against a rig: how-to/calibration.md
      - Use it from Python: how-to/python.md
      - Run on a cluster: how-to/cluster.md
  - Which model is the rig?: rig.md
  - Specification: spec.md
  # The hook (docs/gen/hooks.py) adds one page per subcommand of drillmc's parser here.
  - Commands:
      - commands/index.md
  - Reference:
      - Configuration: reference/configuration.md
      - HDF5 files: reference/hdf5.md
      - Python API: reference/api.md
  - Accuracy: accuracy.md
  - Performance: performance.md
  - Design (contributors): design.md
