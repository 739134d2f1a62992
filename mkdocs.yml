site_name: mammrl
site_description: Learned path planning for multi-arm manipulators (SAC + HER on TorchRL)
repo_url: ""
theme:
  name: material
  features: [navigation.sections, content.code.copy]
nav:
  - Overview: index.md
  - Installation: installation.md
  - Quickstart: quickstart.md
  - The MDP and the scene format: mdp.md
  - The paper's scene and constants: scene.md
  - Configuration reference: configuration.md
  - Metrics: metrics.md
  - How the learned planner plans: planning.md
  - More arms: scaling.md
  - Industrial arm types (UR5e, Panda): arms.md
  - Timed trajectories for robots: trajectories.md
  - The paper's claims over seeds: results.md
  - Changing workcells (layouts): layouts.md
  - A family of workcells: workcells.md
  - Moving obstacles: moving.md
  - Sweeps on Slurm and Ray: sweeps.md
  - Tutorials:
      - Reproduce Table 3: tutorials/reproduce-table3.md
      - Run the ablation sweep: tutorials/sweeps.md
      - Define a new scene: tutorials/new-scene.md
      - Use the planner API from Python: tutorials/planner-api.md
      - Add an algorithm: tutorials/new-algorithm.md
  - Tuning the fast preset: tuning.md
  - API reference: api.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            docstring_style: google
            show_root_heading: true
markdown_extensions:
  - admonition
  - tables
  - pymdownx.superfences
