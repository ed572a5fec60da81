# The docs site: `mkdocs serve` to read it, `mkdocs build --strict` to check it (tests/test_docs.py).
site_name: hintrl
site_description: LLM hints as soft observations for reinforcement learning
docs_dir: docs
strict: true
exclude_docs: |
  gen_*.py
validation:
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
    anchors: warn
  omitted_files: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      # BENCHMARKS.md and RELIABILITY.md live at the repository's root; a missing one fails.
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - gen-files:
      scripts:
        - docs/gen_cli_reference.py
  - mkdocstrings:
      handlers:
        python:
          paths: [shared/schemas, services/hint-server, clients/rl-trainer, clients/hint-tune]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            heading_level: 3

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - The hint's path: hint-path.md
      - Hint use: hint-use.md
      - The student: student.md
      - The cache: cache.md
      - Scheduling: scheduling.md
  - Domains:
      - The domains: domains.md
      - Your own environment: own-env.md
      - The text domain on TextWorld: text-domain.md
  - The trainer:
      - rl-trainer: trainer.md
      - Hints in your own training loop: own-training-loop.md
      - Hint quality (hint-eval): hint-eval.md
      - Tuning the hinter (hint-tune): hint-tune.md
  - The server:
      - hint-server: server.md
      - The HTTP API: http-api.md
      - The prompt lab: prompt-lab.md
  - Benchmarks:
      - Benchmarks: benchmarks.md
      - Reliability: reliability.md
  - Results:
      - Results: results.md
      - Rerunning them: reruns.md
  - Deployment: deployment.md
  - Reference:
      - CLI: reference/cli.md
      - API: reference/api.md
  - Development: development.md
