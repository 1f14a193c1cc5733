#!/usr/bin/env bash
# The terminal lab left running, as a user would leave it: opens LAB in a 200×60 tmux pane and
# prints the process's resident memory once a minute for MINUTES minutes (issue 23).
#
#   bash benches/tui_memory.sh [LAB] [MINUTES]      (uses target/release/clothlab)
set -euo pipefail
cd "$(dirname "$0")/.."
lab=${1:-labs/pinned4.toml}
minutes=${2:-10}
bin=target/release/clothlab
[ -x "$bin" ] || { echo "build first: cargo build --release" >&2; exit 2; }
session=clothlab-memory-$$
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-$(mktemp -d)}
tmux new-session -d -s "$session" -x 200 -y 60 "$bin $lab"
trap 'tmux kill-session -t "$session" 2>/dev/null || true' EXIT
sleep 2
pid=$(pgrep -n -f "^$bin $lab") || { echo "clothlab did not start" >&2; exit 1; }
first=""
for m in $(seq 1 "$minutes"); do
  sleep 60
  kb=$(awk '/VmRSS/ {print $2}' "/proc/$pid/status")
  first=${first:-$kb}
  awk -v m="$m" -v kb="$kb" -v f="$first" \
    'BEGIN { printf "minute %2d  rss %7.1f MB  (%+.1f %% of minute 1)\n", m, kb / 1e3, (kb - f) * 100 / f }'
done
tmux capture-pane -p -t "$session" | grep -E "fps|speed|steps" | head -3 || true
