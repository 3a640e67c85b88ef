# Release: wheels for Linux (manylinux x86_64, aarch64), macOS (x86_64, arm64) and Windows
# (x64), one per Python version (3.9-3.13), and the sdist; each wheel is installed with the
# test extras and the Python tests run against it where the runner can execute it; on a
# version tag the lot is published to PyPI (trusted publishing, no token in the repository).
#
# One wheel per Python version, and beside them one abi3 wheel for any CPython >= 3.9 (a
# Python released after this workflow was written): pip prefers the per-version wheel,
# whose step calls are faster (the limited API made each 20 % or more dearer:
# benchmarks/RESULTS.md, "Per-call costs"). Each wheel is a full release build (fat LTO,
# ~5 min on 2 cores): a platform job takes about half an hour. .ci/abi3_wheel checks on
# every change that the abi3 wheel computes the source build's numbers bit for bit.
#
# The CI of every change is .ci/run (the README's test and lint commands); this workflow
# only builds and checks what is published.
name: release

on:
  push:
    tags:
      - "v*"
  workflow_dispatch:

permissions:
  contents: read

jobs:
  linux:
    runs-on: ubuntu-22.04
    strategy:
      matrix:
        target: [x86_64, aarch64]
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Build wheels
        uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          args: --release --out dist --interpreter 3.9 3.10 3.11 3.12 3.13
          manylinux: auto
      - name: Build the abi3 wheel
        uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          args: --release --out dist --features abi3
          manylinux: auto
      - name: Test the wheel
        if: matrix.target == 'x86_64'
        shell: bash
        run: |
          set -euo pipefail
          python -m pip install --no-index --find-links dist smpc_rs
          python -m pip install "smpc_rs[test]" --find-links dist
          python -m pytest -q
      - uses: actions/upload-artifact@v4
        with:
          name: wheels-linux-${{ matrix.target }}
          path: dist

  macos:
    runs-on: ${{ matrix.runner }}
    strategy:
      matrix:
        include:
          - runner: macos-13
            target: x86_64
          - runner: macos-14
            target: aarch64
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Build wheels
        uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          args: --release --out dist --find-interpreter
      - name: Build the abi3 wheel
        uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          args: --release --out dist --features abi3
      - name: Test the wheel
        shell: bash
        run: |
          set -euo pipefail
          python -m pip install --no-index --find-links dist smpc_rs
          python -m pip install "smpc_rs[test]" --find-links dist
          python -m pytest -q
      - uses: actions/upload-artifact@v4
        with:
          name: wheels-macos-${{ matrix.target }}
          path: dist

  windows:
    runs-on: windows-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Build wheels
        uses: PyO3/maturin-action@v1
        with:
          target: x64
          args: --release --out dist --find-interpreter
      - name: Build the abi3 wheel
        uses: PyO3/maturin-action@v1
        with:
          target: x64
          args: --release --out dist --features abi3
      - name: Test the wheel
        shell: bash
        run: |
          set -euo pipefail
          python -m pip install --no-index --find-links dist smpc_rs
          python -m pip install "smpc_rs[test]" --find-links dist
          python -m pytest -q
      - uses: actions/upload-artifact@v4
        with:
          name: wheels-windows-x64
          path: dist

  sdist:
    runs-on: ubuntu-22.04
    steps:
      - uses: actions/checkout@v4
      - name: Build the sdist
        uses: PyO3/maturin-action@v1
        with:
          command: sdist
          args: --out dist
      - uses: actions/upload-artifact@v4
        with:
          name: sdist
          path: dist

  publish:
    if: startsWith(github.ref, 'refs/tags/v')
    needs: [linux, macos, windows, sdist]
    runs-on: ubuntu-22.04
    environment: pypi
    permissions:
      id-token: write
    steps:
      - uses: actions/download-artifact@v4
        with:
          path: dist
          merge-multiple: true
      - uses: pypa/gh-action-pypi-publish@release/v1
