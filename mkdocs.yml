# The documentation site: `mkdocs build --strict` (tests/test_docs_site.py builds it).
# Pages are the files of docs/; the README's sections are included in them, not copied, and the
# config, CLI and API references are generated from the pydantic models, the argument parser and
# the docstrings (all by docs/hooks.py).
site_name: gesp-evo
site_description: Evolutionary robotics with generalized early stopping (GESP)
docs_dir: docs
exclude_docs: |
  hooks.py
hooks:
  - docs/hooks.py
theme:
  name: material
  features: [navigation.sections, content.code.copy]
markdown_extensions:
  - admonition
  - tables
  - toc: {permalink: true}
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            docstring_options: {warn_unknown_params: false, warn_missing_types: false}
nav:
  - Home: README.md
  - Getting started: getting-started.md
  - Concepts: concepts.md
  - Running experiments: experiments.md
  - Worlds:
      - The 2D world: modular2d.md
      - Body encodings: encodings.md
      - The arena: arena.md
      - Optional testbeds: testbeds.md
  - Nested runs: nested.md
  - Stoppers: stopping.md
  - Learners:
      - Learners and censoring: learners.md
      - NIPES: nipes.md
      - NEAT: neat.md
  - Reports and DataFrames: reports.md
  - Suites on a cluster: cluster.md
  - Resume and faults: resume.md
  - Benchmarks: benchmarks.md
  - Extending: extending.md
  - Reference:
      - Config: reference/config.md
      - Command line: reference/cli.md
      - Editor schema: reference/schema.md
      - API:
          - reference/api/index.md
          - gesp_evo.analysis: reference/api/analysis.md
          - gesp_evo.experiment: reference/api/experiment.md
          - gesp_evo.evolvers: reference/api/evolvers.md
          - gesp_evo.controllers: reference/api/controllers.md
          - gesp_evo.encodings: reference/api/encodings.md
          - gesp_evo.environments: reference/api/environments.md
          - gesp_evo.evaluation: reference/api/evaluation.md
          - gesp_evo.stopping: reference/api/stopping.md
          - gesp_evo.errors: reference/api/errors.md
