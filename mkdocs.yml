# The documentation site: `pip install -e '.[docs]' && mkdocs build --strict` (or `mkdocs serve`).
# The pages are the Markdown files under docs/; the API reference is generated from the docstrings.
site_name: fingerlift
site_description: Plan two-finger movements that lift deformable 2D objects off a table.
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  tools/

theme:
  name: material
  font: false          # no web fonts: the built site needs no network
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            extensions:
              - docs/tools/rst_roles.py:RstRoles   # Sphinx roles of the docstrings as inline code

validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

nav:
  - Home: index.md
  - Start here:
      - Tutorial, your own object: tutorial.md
      - The example ellipse: ellipse.md
      - The paper's Fig. 3: paper.md
  - Guides:
      - Exact mechanics: exact-mechanics.md
      - "Exact mechanics: where the time goes": speed.md
      - Verdicts: verdicts.md
      - Certificates: certificates.md
      - Solid objects: solids.md
      - Every node on the table: table-contact.md
      - 3-D objects: solid3d.md
      - 3-D contact: contact3d.md
      - "Planning lifts of 3-D objects": plan3d.md
      - Sweeps and clusters: sweeps.md
      - Physics engines: engines.md
      - The HTML viewer: viewer.md
  - Reference:
      - Scenario file: scenario.md
      - Outputs: outputs.md
      - Output folders and stores: output-folders.md
      - Command line: cli.md
      - API:
          - Overview: api/index.md
          - The package: api/package.md
          - fem: api/fem.md
          - planning: api/planning.md
          - hollow: api/hollow.md
          - solid: api/solid.md
          - solid3d: api/solid3d.md
          - sweep: api/sweep.md
          - certcheck: api/certcheck.md
          - engines: api/engines.md
          - viz: api/viz.md
  - Inside:
      - How it works: how-it-works.md
      - Architecture: architecture.md
      - Benchmarks: benchmarks.md
      - Limits: limits.md
      - Mutation score: mutation.md
