# pre-commit install  (then these run on every commit; `pre-commit run --all-files` runs them now)
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.8  # the ruff this project is checked with (pyproject: ruff>=0.17)
    hooks:
      - id: ruff
      - id: ruff-format
  - repo: local
    hooks:
      - id: import-contract
        name: the package's import contract (layers, no circle)
        entry: python -m pytest -q -p no:cacheprovider tests/test_layers.py
        language: system
        pass_filenames: false
        files: ^(vsr_mj/|tests/test_layers.py|docs/design.md)
      - id: dead-code
        name: dead code (vulture, high confidence)
        entry: python -m vulture vsr_mj tests/vulture_allow.py --min-confidence 80
        language: system
        pass_filenames: false
        files: ^vsr_mj/
