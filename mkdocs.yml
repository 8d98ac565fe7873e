site_name: toystar
site_description: A fast, tested SPH simulator of a polytropic toy star
# The address the site is served from: its pages' links and 404.html's assets are made
# absolute from it, so the site works under a sub-path. toystar has no public host yet
# (pyproject.toml: no [project.urls]); this placeholder is the local server's
# (`mkdocs serve`). Set the real address here when the site is published.
site_url: http://127.0.0.1:8000/toystar/
docs_dir: docs
# the site is built offline (no fonts or inventories fetched), and checked with --strict
theme:
  name: material
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    primary: indigo
exclude_docs: |
  _hooks/
  *.json
hooks:
  - docs/_hooks/parameters.py
  - docs/_hooks/code_layout.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight:
      pygments_lang_class: true  # the block's language as a class (assets/extra.css reads it)
  # $...$ and $$...$$ in the pages, rendered by the KaTeX vendored in docs/assets/katex/
  - pymdownx.arithmatex:
      generic: true
extra_css:
  - assets/katex/katex.min.css
  - assets/extra.css
extra_javascript:
  - assets/katex/katex.min.js
  - assets/katex/contrib/auto-render.min.js
  - assets/math.js
plugins:
  - search
  - mkdocs-jupyter:      # docs/notebook.ipynb as a page, with the outputs it holds (not executed here)
      execute: false
      include_source: true
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            heading_level: 3
            members_order: source
            show_signature_annotations: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - "Tutorial: the exercise": tutorial.md
  - User guide:
      - Scenes and effects: scenes.md
      - Adaptive smoothing lengths: adaptive-h.md
      - Artificial viscosity: viscosity.md
      - Self-gravity: self-gravity.md
      - Affine toy stars: affine.md
      - What accuracy costs: accuracy.md
      - Numerical stability: stability.md
      - Failure modes: failure-modes.md
      - Performance: performance.md
      - Snapshots and the field's readers: snapshots.md
      - "Looking at a run: ParaView, the browser": looking-at-a-run.md
      - Python API: api.md
      - "The API in a notebook": notebook.ipynb
  - Reference:
      - Parameters: parameters.md
      - Physics: physics.md
      - API reference: reference.md
  - Developer guide:
      - Code layout: developer/code-layout.md
      - Add an effect: developer/add-an-effect.md
      - Add a pair term: developer/add-a-pair-term.md
      - Add a kernel: developer/add-a-kernel.md
      - Schemes: developer/schemes.md
      - The compile machinery: developer/compile-machinery.md
      - Add a scene: developer/add-a-scene.md
  - Cite and license: cite.md
