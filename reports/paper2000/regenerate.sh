#!/usr/bin/env bash
# Regenerate reports/paper2000: the paper's sweep on this machine, as two run directories,
# each with its HTML report (OUT/main/report/index.html, OUT/figure2/report/index.html):
#
#   main     scenarios/paper2000/sweep.toml at 256x256, the 24 random views, magnifications
#            1, 2, 4, 8, every renderer, against the reference (Table 3, Figure 1, speed
#            against accuracy, image sheet, view-sphere maps, counters);
#   figure2  scenarios/paper2000/figure2_sizes.toml: image sizes 64-1024 at magnification 1,
#            the 24 random views, every renderer, timing only (Figure 2).
#
# Usage, from the repository root:
#
#   bash reports/paper2000/regenerate.sh [OUT]          # OUT defaults to reports/paper2000
#
# A smaller run (for a smoke test) passes extra `vrbench run` options to each run through
# MAIN_OPTS and FIGURE2_OPTS; they come after this script's own, so they override them, e.g.
#
#   MAIN_OPTS="--views random-00 --magnifications 1,2" \
#   FIGURE2_OPTS="--views random-00 --sizes 64,128,256" \
#   bash reports/paper2000/regenerate.sh /tmp/paper2000-smoke
#
# An interrupted run resumes where it stopped with RESUME=1 (same OUT and options).
# Needs the six paper datasets in $VRBENCH_DATA (`vrbench datasets`).
set -euo pipefail

out="${1:-reports/paper2000}"
vrbench="${VRBENCH:-vrbench}"
if [[ "${RESUME:-0}" == 1 ]]; then again=(--resume); else again=(--overwrite); fi

# shellcheck disable=SC2086  # the *_OPTS are option lists, split on purpose
"$vrbench" run scenarios/paper2000/sweep.toml --sizes 256 --views 'random-*' \
    --out "$out/main" "${again[@]}" ${MAIN_OPTS:-}
# shellcheck disable=SC2086
"$vrbench" run scenarios/paper2000/figure2_sizes.toml \
    --out "$out/figure2" "${again[@]}" ${FIGURE2_OPTS:-}
"$vrbench" report "$out/main"
"$vrbench" report "$out/figure2"
echo "wrote $out/main/report/index.html and $out/figure2/report/index.html"
