# pre-commit hooks of empc (https://pre-commit.com). Use them from a controller
# repository's .pre-commit-config.yaml; see "pre-commit" in README.md.
- id: empc-export-check
  name: empc exports are up to date
  description: Regenerate out/<name>.py of each changed problem in memory and fail when the committed file differs.
  entry: empc check-export --skip-non-problems
  language: python
  files: \.ya?ml$
- id: empc-verify
  name: empc verify (explicit law vs online solver)
  description: Sample each changed problem's parameters and compare the explicit law and its export with an online solver.
  entry: empc verify --samples 200 --skip-non-problems
  language: python
  files: \.ya?ml$
