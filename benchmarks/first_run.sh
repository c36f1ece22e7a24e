#!/usr/bin/env bash
# The first run, whole wall clock: a fresh clone of this checkout, a fresh venv and an empty HOME,
# then `pip install -e . && woodbake examples/vase.obj` (the kernels compile: nothing is cached).
#   bash benchmarks/first_run.sh [auto|off]     # off: WOODBAKE_COMPILE_AHEAD=off, the one-core compile
# Prints pip's seconds, the bake's line and the total. Needs the machine's pip index / wheel folder
# (PIP_FIND_LINKS is passed through) and git.
set -euo pipefail
mode=${1:-auto}
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
py=${PYTHON:-python3}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/home"
git clone -q "$here" "$work/src"
"$py" -m venv "$work/venv"
cd "$work/src"
s=$(date +%s.%N)
env -i PATH="$work/venv/bin:/usr/bin:/bin" HOME="$work/home" PIP_FIND_LINKS="${PIP_FIND_LINKS:-}" \
    PIP_DISABLE_PIP_VERSION_CHECK=1 WOODBAKE_COMPILE_AHEAD="$mode" bash -c \
    'pip install -q -e . 2>&1 | grep -v WARNING || true; echo "pip $(echo "$(date +%s.%N) - '"$s"'" | bc) s"; woodbake examples/vase.obj'
echo "first run total ($mode): $(echo "$(date +%s.%N) - $s" | bc) s"
