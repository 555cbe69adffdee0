site_name: mobipush
site_description: Learning-based pushing with non-holonomic mobile robots
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Quickstart: quickstart.md
  - Concepts: concepts.md
  - Tutorials:
      - Push a new object: tutorials/new-object.md
      - Tune the controller: tutorials/tune-controller.md
      - Run the thesis tables: tutorials/thesis-tables.md
      - Push between obstacles: tutorials/obstacles.md
      - On the robot (ROS): tutorials/robot.md
      - Many episodes at once: tutorials/scale.md
      - Faults of a real lab: tutorials/faults.md
  - Reference:
      - Command line: cli.md
      - Python API: api.md
      - What is built: capabilities.md
  - Development: development.md
hooks:
  - docs/hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: false
            show_root_toc_entry: false
            heading_level: 3
            members_order: source
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - mkdocs-click
validation:
  nav:
    omitted_files: warn
  links:
    not_found: warn
    anchors: warn
