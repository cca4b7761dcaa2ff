#!/usr/bin/env bash
# Runs every fuzz target for a bounded time and prints, per target, the total
# executions, executions per second and crashes.
#
#   fuzz/run.sh [seconds-per-target] [jobs-in-parallel] [target...]
#
# Defaults: 60 s per target, 2 targets at a time, all targets. Needs the nightly
# toolchain and cargo-fuzz (`cargo install cargo-fuzz`). Each target's working
# corpus is fuzz/corpus/<target> (not committed); the committed seeds are
# fuzz/seeds/<target>. Crash inputs land in fuzz/artifacts/<target>/; logs in
# fuzz/logs/<target>.log. Runs under `nice -n 10` (other builds share the cores).
# Exit status: 1 if any target crashed.
set -uo pipefail
cd "$(dirname "$0")"
secs=${1:-60}
jobs=${2:-2}
shift $(( $# > 2 ? 2 : $# ))
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(pack_from_bytes classify load_obj load_stl load_facet)

# Release with debug assertions: integer overflow panics count as findings.
flags=(--release --debug-assertions)
nice -n 10 cargo +nightly fuzz build "${flags[@]}" || exit 2
mkdir -p logs
run_one() {
  local t=$1
  mkdir -p "corpus/$t" "artifacts/$t"
  nice -n 10 cargo +nightly fuzz run "${flags[@]}" "$t" "corpus/$t" "seeds/$t" -- \
    -max_total_time="$secs" -print_final_stats=1 -rss_limit_mb=2048 -timeout=10 \
    >"logs/$t.log" 2>&1
  echo $? >"logs/$t.rc"
}
running=0
for t in "${targets[@]}"; do
  run_one "$t" &
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then
    wait -n
    running=$((running - 1))
  fi
done
wait

status=0
printf '%-16s %12s %10s %8s %8s\n' target executions exec/s crashes rc
for t in "${targets[@]}"; do
  log="logs/$t.log"
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  crashes=$(find "artifacts/$t" -type f \( -name 'crash-*' -o -name 'oom-*' -o -name 'timeout-*' -o -name 'leak-*' \) | wc -l)
  rc=$(cat "logs/$t.rc" 2>/dev/null || echo '?')
  printf '%-16s %12s %10s %8s %8s\n' "$t" "${execs:-?}" "${rate:-?}" "$crashes" "$rc"
  if [ "$crashes" -gt 0 ] || [ "$rc" != 0 ]; then status=1; fi
done
exit $status
