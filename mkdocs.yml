# Documentation site: `pip install -e ".[docs]" && mkdocs build --strict` (CI: .ci/run).
site_name: ugvnet
site_description: Reliable routing for tactical UGV ad hoc networks
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
extra_javascript:
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            # The docstrings mix numpy-style sections with free text; the Google parser
            # renders both without misreading prose as parameters.
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
nav:
  - Home: index.md
  - Python API: python-api.md
  - Extending ugvnet: extending.md
  - Architecture: architecture.md
  - Models:
      - Mobility: mobility.md
      - Tracking: tracking.md
      - Estimators: estimators.md
      - AODV: aodv.md
      - AODV-LocPred: locpred.md
      - Network simulator: netsim.md
      - Reachability bound: reachability.md
  - Experiments: experiments.md
  - Work budget: budget.md
  - Validation against ns-3: ns3-validation.md
  - Real sockets (emulate, node): emulate.md
  - Run view: view.md
  - API reference:
      - reference/index.md
      - reference/api.md
      - reference/plugins.md
      - reference/config.md
      - reference/routing.md
      - reference/estimation.md
      - reference/mobility.md
      - reference/netsim.md
      - reference/live.md
      - reference/view.md
exclude_docs: |
  notebooks/
