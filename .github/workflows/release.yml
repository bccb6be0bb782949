# Wheels for every platform crashmc supports, the sdist, and their publication on PyPI by
# trusted publishing when a version tag (v*) is pushed. Built from `maturin generate-ci github`
# (maturin 1.16), trimmed to the platforms below: one abi3 wheel per platform serves every
# CPython from 3.10. Each wheel is installed in a fresh environment without Rust and tested
# before anything is published. Checked with actionlint by .ci/run; it runs only on GitHub.
name: release

on:
  push:
    tags:
      - "v*"
  workflow_dispatch:

permissions:
  contents: read

jobs:
  wheels:
    name: wheel ${{ matrix.os }} ${{ matrix.target }}
    runs-on: ${{ matrix.runner }}
    strategy:
      fail-fast: false
      matrix:
        include:
          - { os: linux, runner: ubuntu-22.04, target: x86_64, manylinux: "2014" }
          - { os: linux, runner: ubuntu-22.04-arm, target: aarch64, manylinux: "2014" }
          - { os: macos, runner: macos-15-intel, target: x86_64, manylinux: "" }
          - { os: macos, runner: macos-latest, target: aarch64, manylinux: "" }
          - { os: windows, runner: windows-latest, target: x64, manylinux: "" }
    steps:
      - uses: actions/checkout@v6
      - uses: actions/setup-python@v6
        with:
          python-version: "3.10"
      - name: Build the wheel
        uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          args: --release --out dist
          manylinux: ${{ matrix.manylinux || 'auto' }}
      - name: Test the installed wheel (no Rust on PATH is needed)
        shell: bash
        run: |
          python -m venv wheel-env
          if [ -f wheel-env/Scripts/activate ]; then . wheel-env/Scripts/activate; else . wheel-env/bin/activate; fi
          wheel=$(ls dist/crashmc-*.whl)
          python -m pip install "${wheel}[test]"
          python -c "import crashmc, sys; print(crashmc.__file__); sys.exit('crashmc' not in crashmc.__file__)"
          python -m pytest -q
          crashmc demo
      - uses: actions/upload-artifact@v6
        with:
          name: wheel-${{ matrix.os }}-${{ matrix.target }}
          path: dist

  sdist:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v6
      - name: Build the sdist
        uses: PyO3/maturin-action@v1
        with:
          command: sdist
          args: --out dist
      - uses: actions/upload-artifact@v6
        with:
          name: sdist
          path: dist

  publish:
    name: publish to PyPI
    runs-on: ubuntu-latest
    if: ${{ startsWith(github.ref, 'refs/tags/v') }}
    needs: [wheels, sdist]
    environment: pypi
    permissions:
      # trusted publishing: PyPI trusts this workflow's OIDC token, no API token is stored
      id-token: write
      attestations: write
    steps:
      - uses: actions/download-artifact@v7
        with:
          path: dist
          merge-multiple: true
      - name: Attest the artifacts
        uses: actions/attest@v4
        with:
          subject-path: "dist/*"
      - name: Publish
        uses: pypa/gh-action-pypi-publish@release/v1
        with:
          packages-dir: dist
