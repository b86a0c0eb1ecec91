# The lint and type checks of .ci/run, on every commit:
#   pip install -e ".[dev]" && pre-commit install      (pre-commit run --all-files: all files now)
# ruff at the version pinned in pyproject.toml's `lint` extra (change both together), from
# PyPI; configuration in pyproject.toml's [tool.ruff].
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --fix --force-exclude
        language: python
        additional_dependencies: ["ruff==0.17.7"]
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: ruff format --force-exclude
        language: python
        additional_dependencies: ["ruff==0.17.7"]
        types_or: [python, pyi]
      # types: the project's environment (`pip install -e ".[lint]"`), since mypy must see
      # the installed dependencies; configuration in pyproject.toml's [tool.mypy]
      - id: mypy
        name: mypy
        entry: mypy
        language: system
        pass_filenames: false
        types_or: [python, pyi]
