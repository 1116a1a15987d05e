site_name: kinoreach
site_description: Reach-avoid sets and safe state-feedback velocity control of robot manipulators along a path
repo_name: kinoreach
strict: true
docs_dir: docs
# the hook is code, not a page
exclude_docs: |
  hooks.py
# broken links and anchors are errors under --strict, not notes
validation:
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
    anchors: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow

hooks:
  - docs/hooks.py

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      # the guides include the example scripts as they are shipped
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            # `#:` comments above constants (kinoreach.tolerances) are their docstrings
            extensions: [griffe_sphinx]
            show_root_heading: true
            show_root_full_path: false
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - Guides:
      - guides/index.md
      - 01 The paper's UR5 experiment: guides/01_paper_ur5.md
      - 02 Retime a planner's CSV: guides/02_retime_csv.md
      - 03 Fastest and fixed-duration trajectories: guides/03_fastest_and_duration.md
      - 04 Start from a moving state: guides/04_moving_start.md
      - 05 Chains and roadmaps: guides/05_chain_and_roadmap.md
      - 06 Batch runs on Dask: guides/06_batch_on_dask.md
      - 07 A payload you do not know exactly: guides/07_uncertain_payload.md
  - Command line: cli.md
  - How it works: how_it_works.md
  - The paper map: paper_map.md
  - API reference:
      - api/index.md
      - model: api/model.md
      - xset: api/xset.md
      - flow: api/flow.md
      - motion: api/motion.md
      - reachavoid: api/reachavoid.md
      - plan: api/plan.md
      - io: api/io.md
      - batch: api/batch.md
      - errors: api/errors.md
      - tolerances: api/tolerances.md
  - Benchmarks: benchmarks.md
