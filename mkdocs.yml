site_name: torchhand
site_description: TorchRL components for tactile in-hand manipulation with the MuJoCo Shadow Dexterous Hand
docs_dir: docs
theme:
  name: material
  features: [navigation.sections, content.code.copy]
nav:
  - Home: index.md
  - Quickstart: quickstart.md
  - Concepts: concepts.md
  - Architecture: architecture.md
  - Compose it yourself: compose.md
  - Tasks: tasks.md
  - Algorithms: algorithms.md
  - Synergies: synergies.md
  - Configs and sweeps: configs.md
  - Tuning: tuning.md
  - Testing: testing.md
  - Forward model: forward_model.md
  - Representations: representations.md
  - Experiments: experiments.md
  - Results:
      - Summary: results.md
      - "The campaign: experiment 2, every seed": results-campaign.md
      - Tuning results: results-tuning.md
      - "MuJoCo 4: the reruns": results-mujoco4.md
      - "Experiment 1: PPO vs SAC": experiment-1-ppo-vs-sac.md
      - "Experiment 2: the controller on the cube": experiment-2-controller.md
      - "Experiment 3: the object curriculum": experiment-3-curriculum.md
      - "Experiment 4: the forward model": experiment-4-forward-model.md
      - "Experiment 5: the code vs the raw state": experiment-5-fm-vs-state.md
      - "Experiment 6: synergies": experiment-6-synergies.md
      - "Experiment 7: representations": experiment-7-representations.md
      - "What went wrong: the rotate NaN": results-rotate-nan.md
      - History: history.md
  - Scaling: scaling.md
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
            docstring_options: {warn_missing_types: false, warn_unknown_params: false}
            members_order: source
markdown_extensions:
  - tables
  - admonition
  - pymdownx.superfences
validation:
  links:
    not_found: warn
