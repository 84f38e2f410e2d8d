site_name: plugwork
site_description: Plug-and-work modular robots without ROS
docs_dir: docs
strict: true
nav:
  - Home: index.md
  - Engineering notes: NOTES.md
  - API reference:
      - The pipeline: api/pipeline.md
      - Assembly: api/assembly.md
      - Bus: api/bus.md
      - Topology: api/topology.md
      - Catalog: api/catalog.md
      - Model: api/model.md
      - Control: api/control.md
      - Runtime: api/runtime.md
      - Recordings: api/record.md
      - Simulation: api/sim.md
      - Identification and the module store: api/identify.md
      - Drawing: api/drawing.md
      - Design assistant: api/design.md
      - Service and client: api/service.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            show_source: false
            show_root_heading: true
            members_order: source
            docstring_style: sphinx
            filters: ["!^_"]
            show_if_no_docstring: true
            heading_level: 2
