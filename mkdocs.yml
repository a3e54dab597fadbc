site_name: casadi-am
site_description: Prespecified-performance kinematic tracking control for aerial manipulators, in CasADi
repo_url: https://github.com/casadi-am/casadi-am
docs_dir: docs
site_dir: site
strict: true
theme:
  name: readthedocs
nav:
  - Home: index.md
  - User guide:
      - Architecture: architecture.md
      - Scenarios, moving objects, own controllers: scenarios.md
      - Your own robot: vehicles.md
      - The simulator: simulator.md
      - Running studies: running.md
      - QP backends: backends.md
      - Generated C: codegen.md
      - On a vehicle: integration.md
      - Plants: plants.md
      - Grasp and carry: carry.md
      - Robustness: robustness.md
      - Estimation: estimation.md
      - Feasibility: feasibility.md
      - Results: results.md
      - Anti-windup: anti-windup.md
      - The paper: paper.md
  - API reference:
      - casadi_am: api/index.md
      - casadi_am.model: api/model.md
      - casadi_am.tracking: api/tracking.md
      - casadi_am.allocation: api/allocation.md
      - casadi_am.backends: api/backends.md
      - casadi_am.controllers: api/controllers.md
      - casadi_am.sim: api/sim.md
      - casadi_am.studies: api/studies.md
      - casadi_am.native: api/native.md
      - casadi_am.codegen: api/codegen.md
validation:
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
