repos:
  - repo: local
    hooks:
      - id: nbstripout
        name: nbstripout (strip notebook outputs, counts and widget state)
        entry: nbstripout
        language: system
        files: \.ipynb$
