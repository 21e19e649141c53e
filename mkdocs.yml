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
  - Compose it yourself: compose.md
  - Tasks: tasks.md
  - Synergies: synergies.md
  - Configs and sweeps: configs.md
  - Tuning: tuning.md
  - Testing: testing.md
  - Forward model: forward_model.md
  - Representations: representations.md
  - Experiments: experiments.md
  - Results: results.md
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
