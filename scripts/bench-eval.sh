#!/usr/bin/env bash
# Evaluation throughput bench (issue 16's goal: >= 5,000 offline episodes per hour on the
# 60-episode generated set on 2 cores, memory flat over a long run).
#
#   bash scripts/bench-eval.sh            # the 60-episode set, 1 and 2 workers
#   bash scripts/bench-eval.sh --long     # also a 1,200-episode set (RSS sampled every 5 s)
#
# Needs ../shared/assets/furniture/catalog (the set's furnished houses) and a release build
# (`cargo build --release`). Prints episodes per hour beside the goal, the scaling from a
# second worker (measured in the same invocation), and peak RSS (VmHWM) of each run.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/panonav
catalog=../shared/assets/furniture/catalog
[ -x "$bin" ] || { echo "no $bin: run cargo build --release first" >&2; exit 1; }
[ -d "$catalog" ] || { echo "no $catalog: the furnished houses need the shared furniture catalog" >&2; exit 1; }
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
chmod 700 "$XDG_RUNTIME_DIR"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# run SET WORKERS LABEL: one evaluation; prints episodes/hour and peak RSS
run() {
  local set=$1 workers=$2 label=$3
  local out="$work/out-$label-$workers"
  "$bin" eval "$set" --out "$out" --workers "$workers" -q > "$work/log" 2>&1 &
  local pid=$! peak=0 rss
  while kill -0 $pid 2>/dev/null; do
    rss=$(awk '/VmRSS/ {print $2}' /proc/$pid/status 2>/dev/null || echo 0)
    [ -n "$rss" ] && [ "$rss" -gt "$peak" ] && peak=$rss
    [ "$label" = long ] && echo "  t=$(date +%s) records=$(wc -l < "$out/results.jsonl" 2>/dev/null || echo 0) rss_kb=$rss" >> "$work/rss-$label"
    sleep 5
  done
  wait $pid || { cat "$work/log" >&2; exit 1; }
  local eph
  eph=$(grep -o '([0-9]* episodes/hour)' "$work/log" | tr -dc 0-9)
  echo "$label set, $workers worker(s): $eph episodes/hour, peak RSS $((peak / 1024)) MiB (sampled every 5 s); $(grep -c . "$out/results.jsonl") records"
  echo "$eph" > "$work/eph-$label-$workers"
}

gen() { "$bin" episodes gen "$@" > "$work/gen.log" 2>&1 || { cat "$work/gen.log" >&2; exit 1; }; }
gen --seed 1 --houses 5 --episodes-per-house 10 --furnished "$catalog" -o "$work/bench"
run "$work/bench/episodes.json" 1 bench
run "$work/bench/episodes.json" 2 bench
one=$(cat "$work/eph-bench-1") two=$(cat "$work/eph-bench-2")
verdict=$([ "$two" -ge 5000 ] && echo PASS || echo MISS)
echo "goal >= 5000 episodes/hour with 2 workers [issue 16]: $two  $verdict; a second worker gives $(python3 -c "print(f'{$two / $one:.2f}x')")"
if [ "${1:-}" = --long ]; then
  gen --seed 3 --houses 5 --episodes-per-house 200 --furnished "$catalog" -o "$work/long"
  run "$work/long/episodes.json" 2 long
  echo "RSS over the long run (first, middle and last samples):"
  n=$(wc -l < "$work/rss-long")
  sed -n "1p;$((n / 2))p;${n}p" "$work/rss-long"
fi
