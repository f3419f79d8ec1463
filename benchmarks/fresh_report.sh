#!/bin/bash
# A fresh install's wait, per source tree: `heavyhaul compile` from empty Numba and
# heavyhaul caches, then the quick report (`heavyhaul reproduce`) from empty run caches.
#
#     mkdir -p /tmp/old && git archive <commit> src | tar -x -C /tmp/old  # the tree to compare
#     bash benchmarks/fresh_report.sh /tmp/old/src src  # each in turn, in the order given
#
# Each tree runs with PYTHONPATH set to it (.venv's packages), its caches and report in
# a new folder /tmp/heavyhaul-fresh-* (left there, about 35 MB each: remove them
# after); prints the wall and CPU time of both steps and the report's own line. Alternate
# the trees over several calls: this machine's speed drifts within an hour.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
PY=${PYTHON:-$root/.venv/bin/python}  # make setup's environment, unless PYTHON says another
for src in "$@"; do
    src=$(cd "$src" && pwd)
    work=$(mktemp -d /tmp/heavyhaul-fresh-XXXX)
    echo "== $src ($(date -u +%H:%M:%S)), caches and report under $work"
    (
        export PYTHONPATH=$src NUMBA_CACHE_DIR=$work/numba HEAVYHAUL_CACHE_DIR=$work/heavyhaul
        cd "$work"
        /usr/bin/time -f "compile: %e s wall, %U + %S s CPU" "$PY" -m heavyhaul compile \
            | grep -E "^compile:|not compiled|not cached"
        /usr/bin/time -f "report: %e s wall, %U + %S s CPU" "$PY" -m heavyhaul reproduce \
            --out "$work/report" 2>&1 | grep -E "^report|wall"
    )
done
