#!/usr/bin/env bash
# Refresh requirements/lock.txt: resolve pyproject's ranges (base dependencies + the test
# extra) afresh in a clean venv and record the exact version of every package installed.
#
#   bash scripts/refresh_lock.sh            # writes requirements/lock.txt
#   PYTHON=python3.11 bash scripts/refresh_lock.sh
#
# The lock's target is CPython 3.11 on linux x86_64; the script refuses another interpreter
# or platform (set LOCK_ANY_PLATFORM=1 to write one anyway, e.g. to compare). Review the
# diff, run the suite (`bash .ci/run`), commit the lock.
set -euo pipefail
cd "$(dirname "$0")/.."
python=${PYTHON:-python3}
lock=requirements/lock.txt

target=$("$python" -c 'import platform, sys; print(f"cp{sys.version_info[0]}{sys.version_info[1]}-{sys.platform}-{platform.machine()}")')
if [[ "$target" != "cp311-linux-x86_64" && -z "${LOCK_ANY_PLATFORM:-}" ]]; then
    echo "refresh_lock.sh: $python is $target; the lock is for cp311-linux-x86_64 (PYTHON=...)" >&2
    exit 2
fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$python" -m venv "$work/venv"
pip=("$work/venv/bin/python" -m pip --quiet --disable-pip-version-check)
"${pip[@]}" install --upgrade pip setuptools
# Non-editable, no constraints: what pyproject's ranges give today.
"${pip[@]}" install "$PWD[test]"
"${pip[@]}" check

{
    echo "# Exact versions of every package vco-cosim and its tests install (base + [test])."
    echo "# Target: CPython 3.11 on linux x86_64 (manylinux wheels); made $(date -u +%F) by"
    echo "# scripts/refresh_lock.sh from pyproject.toml's ranges. Used as constraints:"
    echo "#   pip install -c requirements/lock.txt -e '.[test]'"
    echo "# (README quick start, .ci/run). No hashes: see README, section Installs."
    "${pip[@]}" freeze --all --exclude vco-cosim | LC_ALL=C sort -f -t= -k1,1
} > "$work/lock.txt"
mv "$work/lock.txt" "$lock"
echo "wrote $lock ($(grep -vc '^#' "$lock") packages)"
