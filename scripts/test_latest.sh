#!/usr/bin/env bash
# Drift check: the whole suite against the NEWEST release of every dependency that
# pyproject's ranges allow (no lock), in a fresh venv. A failure here and not in
# `bash .ci/run` (the lock) means an upstream release changed something: fix the code or
# narrow the range before refreshing the lock (scripts/refresh_lock.sh).
#
#   bash scripts/test_latest.sh              # ~8 min on 2 cores
#   bash scripts/test_latest.sh -k ssp       # extra arguments go to pytest
set -euo pipefail
cd "$(dirname "$0")/.."
python=${PYTHON:-python3}

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$python" -m venv "$work/venv"
py="$work/venv/bin/python"
pip=("$py" -m pip --quiet --disable-pip-version-check)
"${pip[@]}" install --upgrade pip setuptools
"${pip[@]}" install --upgrade --upgrade-strategy eager -e '.[test]'
"${pip[@]}" check

echo "== versions that differ from requirements/lock.txt (lock -> newest)"
"${pip[@]}" freeze --all --exclude vco-cosim >"$work/latest.txt"
"$py" - requirements/lock.txt "$work/latest.txt" <<'PY'
import sys

from packaging.utils import canonicalize_name


def pins(path):
    out = {}
    for line in open(path):
        name, sep, version = line.strip().partition("==")
        if sep and not line.startswith("#"):
            out[canonicalize_name(name)] = version
    return out


lock, latest = pins(sys.argv[1]), pins(sys.argv[2])
rows = [
    f"  {name}: {lock.get(name, '-')} -> {latest.get(name, '-')}"
    for name in sorted(set(lock) | set(latest))
    if lock.get(name) != latest.get(name)
]
print("\n".join(rows) if rows else "  none: the lock is the newest")
PY

echo "== ruff (newest) and the suite"
status=0
"$work/venv/bin/ruff" check . || status=1
"$work/venv/bin/ruff" format --check . || status=1
"$work/venv/bin/pytest" -n 2 -m "slow or not slow" -p no:cacheprovider "$@" || status=1
exit "$status"
