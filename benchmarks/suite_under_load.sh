#!/usr/bin/env bash
# Issue 9's load test: `.ci/run` in a fresh clone of REPO, RUNS times in a row, with two
# CPU-bound processes beside it. Each run's log goes to OUT/runN.log, one line per run to
# OUT/series.log, the load average each minute to OUT/loadavg.log.
#
#     bash benchmarks/suite_under_load.sh [RUNS=5] [REPO=.] [OUT=/tmp/suite_under_load]
#
# The burners are started from this script, so they share its session. With the kernel's
# autogroup scheduling on (Debian's default), processes from another terminal would compete as
# one group against the whole suite and take far less than two cores from it.
set -uo pipefail
RUNS=${1:-5}
REPO=$(realpath "${2:-.}")
OUT=$(realpath -m "${3:-/tmp/suite_under_load}")
mkdir -p "$OUT"
CLONE="$OUT/clone"
python3 -c 'while 1: pass' & B1=$!
python3 -c 'while 1: pass' & B2=$!
( while sleep 60; do echo "$(date -u +%T) $(cut -d' ' -f1-3 /proc/loadavg)"; done ) \
    > "$OUT/loadavg.log" & L=$!
trap 'kill $B1 $B2 $L 2>/dev/null' EXIT
passed=0
for i in $(seq 1 "$RUNS"); do
  rm -rf "$CLONE" && git clone -q "$REPO" "$CLONE"
  commit=$(git -C "$CLONE" log -1 --format=%h)
  t0=$(date +%s)
  (cd "$CLONE" && bash .ci/run) > "$OUT/run$i.log" 2>&1
  rc=$?
  [ "$rc" -eq 0 ] && passed=$((passed + 1))
  echo "run $i at $commit: rc=$rc wall=$(( $(date +%s) - t0 ))s" \
       "$(grep -E '[0-9]+ (passed|failed)' "$OUT/run$i.log" | tail -1)" | tee -a "$OUT/series.log"
done
echo "$passed of $RUNS runs passed" | tee -a "$OUT/series.log"
[ "$passed" -eq "$RUNS" ]
