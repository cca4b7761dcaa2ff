#!/usr/bin/env bash
# Issue 13's absolute speed goals read on this machine, beside the caster the issue
# measured (README, "Issue 13"): a 180-look IG sweep of each built-in on all threads
# (goal <= 0.03 s on 2 cores) and a SA = 1 SAL image on one thread (goal <= 1 ms).
#
#   scripts/issue13_goals.sh [ROUNDS] [BASE]
#
# Builds BASE (default de45372, the commit the issue was filed against) in a throwaway
# git worktree (its build kept in target/issue13-base for the next call) and this
# checkout's examples, then runs ROUNDS rounds (default 3) of `ig_bench 3` and
# `sal_bench --runs 3` of both builds in turn, the order alternating by round, so a
# slow spell of a shared machine falls on both. Prints per target the medians over the
# rounds, the ratio of the medians, the range of this checkout's figures, and whether
# the goal is met; the rounds' figures are kept in target/issue13/rounds.tsv.
# Bench-only: neither README command needs it.
set -euo pipefail
rounds=${1:-3}
base=${2:-de45372}
case $rounds in
'' | *[!0-9]* | 0)
  echo "issue13_goals.sh: ROUNDS must be a positive whole number, got '$rounds'" >&2
  exit 2
  ;;
esac
cd "$(dirname "$0")/.."
root=$PWD
if ! git rev-parse --verify --quiet "$base^{commit}" >/dev/null; then
  echo "issue13_goals.sh: BASE '$base' is not a commit of this repository" >&2
  exit 2
fi
out=$root/target/issue13
base_target=$root/target/issue13-base
mkdir -p "$out"

echo "== building this checkout's benches" >&2
cargo build --release --locked -q -p host-gen --example ig_bench --example sal_bench
now_bin=$root/target/release/examples

echo "== building $base's benches (target/issue13-base)" >&2
wt=$(mktemp -d "${TMPDIR:-/tmp}/issue13-base.XXXXXX")
cleanup() { git -C "$root" worktree remove --force "$wt" 2>/dev/null || rm -rf "$wt"; }
trap cleanup EXIT
git worktree add -q --detach -f "$wt" "$base"
(cd "$wt" && CARGO_TARGET_DIR=$base_target cargo build --release --locked -q -p host-gen --example ig_bench --example sal_bench)
base_bin=$base_target/release/examples

# One bench pair of one build: lines "build target ig_sweep_all_s sa1_ms".
run() {
  local who=$1 bin=$2
  # ig_bench's table: the target, then its figures; "sweep all" (all threads) is the
  # last column (8) of de45372's table, and the third after the first "|" in later
  # ones (which add ties and separators before it).
  "$bin/ig_bench" 3 | awk -v who="$who" '
    $1 ~ /^(avalon|sentra|camry|tacoma|mpv)$/ {
      col = 8
      for (i = 2; i <= NF; i++) if ($i == "|") { col = i + 3; break }
      print who, $1, "ig", $col
    }'
  # sal_bench's summary line: "NAME: N scatterers | SA=1 X ms | ...".
  "$bin/sal_bench" --runs 3 | awk -v who="$who" \
    '/scatterers \| SA=1/ { sub(":", "", $1); print who, $1, "sa1", $6 }'
}

: >"$out/rounds.tsv"
for r in $(seq 1 "$rounds"); do
  echo "== round $r of $rounds" >&2
  if [ $((r % 2)) -eq 1 ]; then
    run base "$base_bin" >>"$out/rounds.tsv"
    run now "$now_bin" >>"$out/rounds.tsv"
  else
    run now "$now_bin" >>"$out/rounds.tsv"
    run base "$base_bin" >>"$out/rounds.tsv"
  fi
done

echo
echo "Issue 13's goals: medians of $rounds rounds ($base -> this checkout $(git rev-parse --short HEAD); range of this checkout's)"
sort -k2,2 -k3,3 -k1,1 -k4,4g "$out/rounds.tsv" | awk '
  function median(a, n) { return (n % 2) ? a[(n + 1) / 2] : (a[n / 2] + a[n / 2 + 1]) / 2 }
  function flush() {
    if (key == "") return
    split(key, kk, SUBSEP)
    mb = median(vb, nb); mn = median(vn, nn)
    goal = (kk[2] == "ig") ? 0.03 : 1.0
    unit = (kk[2] == "ig") ? "s" : "ms"
    what = (kk[2] == "ig") ? "180-look IG sweep, all threads" : "SA = 1 image, one thread"
    printf "%-7s %-31s %8.4f -> %8.4f %-2s (x%.3f; %.4f-%.4f)  goal %g %s: %s\n", kk[1], what, mb, mn, unit, mn / mb, vn[1], vn[nn], goal, unit, (mn <= goal) ? "met" : sprintf("missed by %.0f %%", 100 * (mn / goal - 1))
    nb = 0; nn = 0
  }
  {
    k = $2 SUBSEP $3
    if (k != key) { flush(); key = k }
    if ($1 == "base") vb[++nb] = $4; else vn[++nn] = $4
  }
  END { flush() }'
