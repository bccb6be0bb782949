# The documentation site. Build from the repository root (paths below are relative to it):
#   pip install "mkdocs-material>=9" "mkdocstrings[python]>=0.25"
#   mkdocs build --strict -d /tmp/site       (or: mkdocs serve)
site_name: crashmc
site_description: >-
  Rust-accelerated reconstruction of the impact phase of two-vehicle planar collisions:
  Brach momentum and CRASH3 energy methods, Monte Carlo ΔV.
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - toc.follow
    - search.highlight
    - content.code.copy
  palette:
    - media: "(prefers-color-scheme: light)"
      scheme: default
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - media: "(prefers-color-scheme: dark)"
      scheme: slate
      toggle:
        icon: material/brightness-4
        name: Light mode

nav:
  - Home: index.md
  - The impact model: model.md
  - Monte Carlo studies: monte_carlo.md
  - Reconstruction from evidence: reconstruction.md
  - Case files: case_files.md
  - Command line: cli.md
  - Guarantees: guarantees.md
  - Validation: validation.md
  - Performance: performance.md
  - API reference: api.md
  - Gallery:
      - examples/index.md
      - An intersection by both methods: examples/01_intersection_both_methods.ipynb
      - A Monte Carlo ΔV study and its sensitivity: examples/02_mc_sensitivity.ipynb
      - Reconstruction from evidence: examples/03_reconstruction_from_evidence.ipynb
      - NHTSA stiffness in a study: examples/04_nhtsa_stiffness_study.ipynb
  - Contributing: contributing.md

validation:
  nav:
    omitted_files: info
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: info
    unrecognized_links: info

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.snippets:
      # included files (benches/README.md, shipped case files) are read from the repository root
      base_path: ["."]
      check_paths: true

extra_javascript:
  # arithmatex (generic) writes \( ... \) and \[ ... \], MathJax 3's default delimiters
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  # the gallery: examples/ (docs/examples links to it), rendered with the outputs it is stored
  # with; .ci/run executes every notebook (pytest --nbmake) before the site is built
  - mkdocs-jupyter:
      execute: false
      include: ["examples/*.ipynb"]
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # Static analysis of the sources, never an import: the compiled crashmc._core is read
          # from its stub python/crashmc/_core.pyi, so the site builds without the extension.
          paths: [python]
          options:
            allow_inspection: false
            docstring_style: numpy
            docstring_section_style: list
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: false
            members_order: source
            filters: ["!^_"]
            heading_level: 3
            merge_init_into_class: true
            show_if_no_docstring: false

# the generator of cli.md, not a page
exclude_docs: |
  tools/
