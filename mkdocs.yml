site_name: rs-gym
site_description: Risk shadowing (Puphal & Eggert, 2023) for behavior planners and RL, on highway-env
repo_url: https://example.invalid/rs-gym
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            members_order: source
            show_root_heading: true
            heading_level: 2
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
nav:
  - Home: index.md
  - Quickstart: quickstart.md
  - Using the filter: filter.md
  - The environments: environments.md
  - Stock highway-env envs: stock.md
  - The Risk Maps planner: planner.md
  - Results: results.md
  - The paper and this reproduction: paper.md
  - Reinforcement learning:
      - Overview: rl.md
      - The RL task and the comparison: rl/dense_v1.md
      - PPO on truck_obstruction: rl/results.md
      - PPO on dense traffic (v0): rl/dense.md
      - Stock intersection-v0: rl/stock.md
  - Audits:
      - Stock envs: audit/stock_results.md
      - Stock envs, seeds 1000-1199: audit/stock_results_seed1000.md
  - Scale-out on Ray: ray.md
  - Robustness and trust: robustness.md
  - Performance: performance.md
  - Layout: layout.md
  - API reference: api.md
