site_name: rheoframe
site_description: Rheology of biological tissue and soft matter — tensorial constitutive models, protocols and a vertex-model backend
repo_name: rheoframe
docs_dir: docs
exclude_docs: |
  _hooks/
hooks:
  - docs/_hooks/source_layout.py
  - docs/_hooks/gallery.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow
  palette:
    - scheme: default

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [build/griffe]
          options:
            docstring_style: numpy
            docstring_section_style: table
            members_order: source
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_if_no_docstring: false
            filters: ["!^_"]
            heading_level: 2

validation:
  omitted_files: info      # pages land before they join the nav
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - Architecture: architecture.md
  - Conventions: conventions.md
  - Reliability: reliability.md
  - Protocols:
      - Oscillatory shear: oscillatory.md
      - LAOS analysis: laos.md
      - Step strain: step_strain.md
      - Cessation: cessation.md
      - Creep: creep.md
      - Planar extension: extension.md
  - Vertex model: vertex.md
  - Sweeps: sweeps.md
  - Fitting: fitting.md
  - "The paper's loop": paper.md
  - Gallery: gallery.md
  - Benchmarks:
      - Work-precision: work_precision.md
      - Choosing the method: solver_choice.md
      - Per-protocol timings: protocols_benchmark.md
      - Against peers: peers.md
  - API reference:
      - api/index.md
      - Package: api/rheoframe.md
      - Models: api/models.md
      - Vertex model: api/vertex.md
      - Protocols: api/protocols.md
      - Flows and materials: api/flow.md
      - Writing models: api/model.md
      - Responses: api/response.md
      - Solvers: api/solvers.md
      - Compiled-code cache: api/cache.md
      - Sweeps: api/sweep.md
      - Fitting: api/fit.md
      - Analysis: api/analysis.md
      - Figures: api/figures.md
      - Command line: api/cli.md
