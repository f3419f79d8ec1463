site_name: heavyhaul
site_description: Nonlinear longitudinal dynamics of heavy-haul train couplers
docs_dir: docs
site_dir: site
theme:
  name: readthedocs
  navigation_depth: 3
strict: true

nav:
  - Overview: index.md
  - The model: model.md
  - Integration: integration.md
  - Analysis: analysis.md
  - Periodic orbits: periodic.md
  - Command line: cli.md
  - Python: python.md
  - Speed: speed.md
  - The paper's phenomena: phenomena.md
  - The report (reproduce): report.md
  - Architecture: architecture.md

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - attr_list

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            allow_inspection: false
            docstring_style: numpy
            docstring_options:
              warn_unknown_params: true
              warn_missing_types: false
            show_source: false
            docstring_section_style: list
            show_root_heading: true
            show_root_full_path: true
            heading_level: 3
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: false
            separate_signature: true
