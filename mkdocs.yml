# The documentation site: `pip install -e '.[docs]' && mkdocs serve` (CI: mkdocs build --strict)
site_name: quadretarget
site_description: Zero-shot retargeting of learned quadruped locomotion policies with hybrid kinodynamic MPC
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Tutorials:
      - Retarget your policy: tutorials/retarget-your-policy.md
      - Bring your robot: tutorials/bring-your-robot.md
      - Run a sweep on a Ray cluster: tutorials/sweep-on-ray.md
  - Read the outputs: outputs.md
  - Reference:
      - Commands, presets, limits: reference.md
      - Robot description files: robots.md
      - Command policies: command-policies.md
      - Self-collision: self-collision.md
      - Robustness: robustness.md
  - API: api.md
  - Results:
      - The paper's cases: reproduction/report.md
      - Any source, any target: matrix/matrix.md
      - "Robustness: built-in trot": sweeps/stress-trot/summary.md
      - "Robustness: A1 trot CSV": sweeps/stress-a1/summary.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 3
            separate_signature: true
            show_signature_annotations: true
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
exclude_docs: |
  *.yaml
  *.json
  *.parquet
validation:
  nav:
    omitted_files: info
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
