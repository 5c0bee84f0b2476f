#!/usr/bin/env bash
# Fails when a tracked file is larger than the limit (default 5 MB): core dumps, logs, datasets
# and build outputs do not belong in the repository. Usage: scripts/check-tracked-sizes.sh [MB]
set -euo pipefail
cd "$(dirname "$0")/.."
limit_mb=${1:-5}
limit=$((limit_mb * 1000 * 1000))
status=0
while IFS= read -r -d '' f; do
  [ -f "$f" ] || continue
  size=$(stat -c %s -- "$f")
  if [ "$size" -gt "$limit" ]; then
    echo "tracked file over ${limit_mb} MB: $f ($size bytes); remove it (git rm --cached) and ignore it" >&2
    status=1
  fi
done < <(git ls-files -z)
exit $status
