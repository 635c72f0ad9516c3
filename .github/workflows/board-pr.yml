# A pull request that changes the committed study (studies/leaderboard.toml), its board, or an
# optimizer: scripts/board_pr.sh runs only the entries that are new or changed against the base
# commit (the committed records resume), writes their rows to the job summary, and fails when the
# committed board is not current. All the logic is in the script (it runs locally the same way:
# CONTRIBUTING.md); this file only provides the toolchains and calls it.
name: board (pull request)

on:
  pull_request:
    paths:
      - studies/leaderboard.toml
      - leaderboard/**
      - optimizers/**
      - python_bindings/python/gfsclik/bench/optimizers.py

permissions:
  contents: read

jobs:
  board:
    runs-on: ubuntu-latest
    timeout-minutes: 360
    env:
      CARGO_TERM_COLOR: never
    steps:
      - uses: actions/checkout@v4
        with:
          fetch-depth: 0 # the base commit's study file is read with `git show`
      - uses: dtolnay/rust-toolchain@stable
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip
          cache-dependency-path: python_bindings/requirements-test.txt
      - uses: actions/cache@v4
        with:
          path: |
            ~/.cargo/registry/index/
            ~/.cargo/registry/cache/
            ~/.cargo/git/db/
            target/
          key: cargo-${{ runner.os }}-${{ hashFiles('Cargo.lock') }}
          restore-keys: |
            cargo-${{ runner.os }}-
      - name: release CLI and the Python package
        run: cargo build --release --locked -p gfsclik && bash scripts/python_env.sh
        env:
          PYTHON: python
      - name: bash scripts/board_pr.sh BASE
        run: bash scripts/board_pr.sh --jobs 2 "$BASE"
        env:
          BASE: ${{ github.event.pull_request.base.sha }}
