site_name: vservo
site_description: Eye-to-hand visual servoing of manipulators without joint sensors (Marchand et al., IJRR 2002)
docs_dir: docs
site_dir: build/site   # build/ is git-ignored
strict: true
# the CLI reference's generator is a build script, not a page
exclude_docs: |
  gen_cli_reference.py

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
  - pymdownx.details

plugins:
  - search
  - gen-files:
      scripts:
        - docs/gen_cli_reference.py
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            members_order: source
            filters: ["!^_"]
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            heading_level: 1

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

nav:
  - Home: index.md
  - Install: install.md
  - Quickstart: quickstart.md
  - Workflows:
      - A recording to joints: workflows/recording-to-joints.md
      - Fiducial tags: workflows/tags.md
      - Replay and sweep: workflows/replay-sweep.md
      - A tolerance study: workflows/tolerance.md
      - "Which law? PBVS, IBVS, 2½-D": workflows/laws.md
      - Calibrate the camera and the rig: workflows/calibration.md
      - Under water: workflows/underwater.md
      - The paper's report: workflows/report.md
      - On a cluster: workflows/cluster.md
  - "Python API: a live arm": python-api.md
  - Architecture: architecture.md
  - Reference:
      - CLI: reference/cli.md
      - Python API:
          - vservo_cli.scenario: reference/api/scenario.md
          - vservo_cli.servo: reference/api/servo.md
          - vservo_cli.control.servo: reference/api/control-servo.md
          - vservo_cli.control.laws: reference/api/control-laws.md
          - vservo_cli.control.ibvs: reference/api/control-ibvs.md
          - vservo_cli.control.hybrid: reference/api/control-hybrid.md
          - vservo_cli.core.geometry: reference/api/core-geometry.md
          - vservo_cli.core.camera: reference/api/core-camera.md
          - vservo_cli.core.target: reference/api/core-target.md
          - vservo_cli.vision.pose: reference/api/vision-pose.md
          - vservo_cli.vision.tracking: reference/api/vision-tracking.md
          - vservo_cli.robot.model: reference/api/robot-model.md
          - vservo_cli.robot.ik: reference/api/robot-ik.md
          - vservo_cli.sim.world: reference/api/sim-world.md
