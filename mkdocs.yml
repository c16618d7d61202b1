site_name: RoboCup CBR team runtime
site_description: Teams of simulated soccer robots that learn their behaviours by case-based reasoning, over Eclipse Zenoh
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - How-tos:
      - Run a match with your own team file: howto/team-file.md
      - Teach a behaviour by teleoperation: howto/teleoperation.md
      - Inspect a casebase: howto/casebase.md
      - Run across two hosts: howto/two-hosts.md
      - Watch a match: howto/watch.md
  - Parts:
      - Foundation: parts/foundation.md
      - Field server: parts/field-server.md
      - CBR engine: parts/cbr.md
      - Agent: parts/agent.md
      - Tracking: parts/tracking.md
      - NAO: parts/nao.md
  - Reference:
      - CLI: reference/cli.md
      - Configuration files: reference/configuration.md
  - Reproducing the papers: papers.md
  - Benchmarks: benchmarks.md
  - Design: design.md

# gen_cli.py is the hook below, not a page.
exclude_docs: |
  gen_cli.py

validation:
  anchors: warn
  unrecognized_links: warn

hooks:
  - docs/gen_cli.py

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.details

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            heading_level: 3
            show_if_no_docstring: false
            filters: ["!^_"]
