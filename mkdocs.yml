# The documentation site: `pip install '.[docs]' && mkdocs build --strict` (offline: no
# plugin fetches anything; the theme's web fonts are off). Sources in docs/.
site_name: paradapt
site_description: Adaptive position-feedback control of parallel robots, with a hardware-abstraction layer
repo_url: ""
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  font: false
  features:
    - content.code.copy
    - navigation.sections
    - navigation.top
    - search.highlight

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            # several parameters documented on one line ("x0, xdot0: ...") are the
            # project's style; they are shown as written
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_submodules: true
            members_order: source
            show_if_no_docstring: false
            heading_level: 2
            show_signature_annotations: false

hooks:
  - docs/hooks/keys.py

exclude_docs: |
  hooks/

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      base_path: [.]
      check_paths: true

validation:
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
    anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Running experiments:
      - Run, compare, plot: guides/running.md
      - Outputs of a run: guides/outputs.md
      - Watching and opening runs: guides/watching.md
      - Recording ROS bags: guides/rosbag.md
  - Scenarios and robots:
      - Scenarios: robots/scenarios.md
      - The paper's two robots: robots/paper-robots.md
      - Described cable robots: robots/described.md
      - CASPR import: robots/caspr.md
      - Workspace and tension distribution: robots/workspace.md
  - Simulation:
      - The simulator: simulation/index.md
      - The robot as built: simulation/robot-as-built.md
      - Plant effects: simulation/plant-effects.md
      - MuJoCo: simulation/mujoco.md
  - Sweeps and tuning: guides/sweeps.md
  - Robustness margins: guides/margins.md
  - Hardware:
      - The hardware path: hardware/index.md
      - Own protocol over CAN and serial: hardware/protocol.md
      - CiA 402 drives: hardware/cia402.md
      - ODrive: hardware/odrive.md
      - Drive checks: hardware/drive-checks.md
      - Cameras and calibration: hardware/cameras.md
      - "The lab PC: install, doctor, homing, deploy": hardware/lab-pc.md
  - Safety:
      - The supervisor and its faults: safety/supervisor.md
      - The safe stop: safety/safe-stop.md
      - Supervisor checks: safety/supervisor-checks.md
  - The paper as implemented:
      - Equations and errata: paper/equations.md
      - Gains, start-up and stability: paper/gains.md
      - "Elastic cables: the composite term": paper/elastic-cables.md
      - Friction and drive inertia in the law: paper/friction.md
  - Measured figures:
      - How the figures are made: figures/index.md
      - Tracking: figures/tracking.md
      - Robustness margins: figures/margins.md
      - Described and CASPR robots: figures/cable-robots.md
      - Control-step and vision speed: figures/speed.md
      - The real-time loop: figures/realtime.md
      - Simulator speed: figures/simulator.md
  - Reference:
      - Command line: reference/cli.md
      - Scenario keys: reference/scenario-keys.md
      - Hardware keys: reference/hardware-keys.md
      - Robot description keys: reference/robot-keys.md
      - Input files: reference/input-files.md
      - Log columns: reference/log-columns.md
      - API:
          - control: reference/api/control.md
          - hal: reference/api/hal.md
          - firmware_bridge: reference/api/firmware_bridge.md
          - vision: reference/api/vision.md
          - sim_backend: reference/api/sim_backend.md
          - paradapt: reference/api/paradapt.md
  - Development: development.md
