site_name: imuedge
site_description: Gyro- and accelerometer-aided deblurring for edge detection, as differentiable Kornia modules
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Physics: physics.md
  - Synthetic data: data.md
  - Network and edge head: network.md
  - Training and sweeps: training.md
  - Evaluation and benchmark: evaluation.md
  - Competing methods: competitors.md
  - Results: results.md
  - The camera–IMU delay: delay.md
  - The paper's experiments: paper-suite.md
  - Real photos: real-photos.md
  - Your own footage: footage.md
  - Performance: performance.md
  - Deviations from the paper: deviations.md
  - Development: development.md
  - API reference: api.md

markdown_extensions:
  - tables
  - admonition
  - attr_list
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

# Broken links and missing anchors fail `mkdocs build --strict`.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

# The committed result figures live under experiments/results/; the hook adds them to the site.
hooks:
  - docs/hooks/result_figures.py

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            extensions:
              - docs/hooks/sphinx_roles.py
            docstring_style: google
            # 'a, b: meaning' documents two parameters at once; the signatures carry the types.
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_root_heading: true
            show_source: false
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
