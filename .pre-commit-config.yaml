# Lint, format and types on every commit: `pip install -e '.[dev]'`, then `pre-commit install`
# once. The hooks run the tools installed in the environment (repo: local): the dev extra's.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: ruff-format
        name: ruff format
        entry: ruff format --force-exclude
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: mypy
        name: mypy
        # the whole package (config in pyproject.toml), not only the staged files: a change can
        # break a module it does not touch
        entry: mypy
        language: system
        types_or: [python, pyi]
        pass_filenames: false
        require_serial: true
