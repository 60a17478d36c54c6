# The documentation site: the pages of docs/ and the API reference generated from the docstrings.
# Build: mkdocs build --strict (tests/test_api_docs.py builds it; the site goes to build/site).
site_name: orca-env
site_description: ORCA collision avoidance as a reproducible PettingZoo benchmark
docs_dir: docs
site_dir: build/site
theme:
  name: mkdocs
  navigation_depth: 3
nav:
  - Home: index.md
  - Design: design.md
  - Solver: solver.md
  - Scenes: scenes.md
  - Environment: environment.md
  - Baselines: baselines.md
  - Benchmark: benchmark.md
  - Training: training.md
  - Contributing: contributing.md
  - Reproduction: REPRODUCTION.md
  - API reference:
      - orca_env: api/orca_env.md
      - orca_env.core: api/core.md
      - orca_env.env: api/env.md
      - orca_env.scenes: api/scenes.md
      - orca_env.world: api/world.md
      - baselines: api/baselines.md
      - training: api/training.md
# The per-table pages of the leaderboard, linked from LEADERBOARD.md.
not_in_nav: |
  leaderboard/
validation:
  links:
    # The pages link files of the repository outside docs/ (README.md, LEADERBOARD.md, the
    # sources), which the site does not hold; tests/test_docs.py checks that every such link
    # resolves in the repository.
    not_found: info
    anchors: warn
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            filters: public
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            members_order: source
            heading_level: 2
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            show_if_no_docstring: true  # every public name, documented or not
