#!/usr/bin/env bash
# Start or stop a Docker engine of our own where none runs, WITHOUT any bridge network:
#   docker/dockerd.sh start     print `export DOCKER_HOST=...` (eval it) once the engine answers
#   docker/dockerd.sh stop      stop the engine this script started (by its PID file)
#   docker/dockerd.sh status    exit 0 when an engine answers on DOCKER_HOST (or ours)
# The engine runs with --bridge=none --iptables=false --ip-masq=false: no docker0, no NAT rules;
# containers can only use --network none or --network host. Its data root is under
# $DUCTBOT_DOCKER_CACHE/dockerd (so built images survive between runs), its socket, PID file
# and exec root under /run/ductbot-dockerd. `start` does nothing when an engine already answers.
# Exit codes: 0 ok, 1 could not start (log: /run/ductbot-dockerd/dockerd.log), 2 usage.
set -euo pipefail
# shellcheck source=docker/lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
run_dir=$(dirname "$docker_own_socket")
pid_file="$run_dir/dockerd.pid"
log_file="$run_dir/dockerd.log"

answers() { timeout 10 docker version --format '{{.Server.Version}}' >/dev/null 2>&1; }

start() {
  if answers; then
    say "an engine already answers on ${DOCKER_HOST:-the default socket}; not starting another"
    [ -n "${DOCKER_HOST:-}" ] && echo "export DOCKER_HOST=$DOCKER_HOST"
    return 0
  fi
  command -v dockerd >/dev/null || die "no dockerd: apt-get install docker.io"
  mkdir -p "$run_dir" "$docker_cache/dockerd"
  # containerd is started by dockerd itself (as its child) when none is configured.
  nohup dockerd --bridge=none --iptables=false --ip-masq=false --ip6tables=false \
    --host "unix://$docker_own_socket" --pidfile "$pid_file" \
    --data-root "$docker_cache/dockerd" --exec-root "$run_dir/exec" \
    > "$log_file" 2>&1 < /dev/null &
  export DOCKER_HOST="unix://$docker_own_socket"
  for _ in $(seq 60); do
    answers && { echo "export DOCKER_HOST=$DOCKER_HOST"; say "engine up (pid $(cat "$pid_file"))"; return 0; }
    sleep 0.5
  done
  tail -n 20 "$log_file" >&2
  die "the engine did not answer within 30 s (log: $log_file)"
}

stop() {
  [ -f "$pid_file" ] || { say "no engine of ours runs (no $pid_file)"; return 0; }
  pid=$(cat "$pid_file")
  if kill -0 "$pid" 2>/dev/null; then
    kill -TERM "$pid"
    for _ in $(seq 60); do kill -0 "$pid" 2>/dev/null || break; sleep 0.5; done
    kill -0 "$pid" 2>/dev/null && die "engine $pid still runs 30 s after SIGTERM"
  fi
  rm -f "$pid_file"
  say "engine $pid stopped"
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status) answers ;;
  *) echo "usage: docker/dockerd.sh start|stop|status" >&2; exit 2 ;;
esac
