#!/usr/bin/env bash
# make serve: a local Redis (unless LBDEM_REDIS_URL is set), the API on $PORT, one worker.
# Ctrl-C (or SIGTERM) stops them all.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
venv=${VENV:-$here/.venv}
bin=$venv/bin
port=${PORT:-8000}
host=${HOST:-127.0.0.1}
export LBDEM_DATA_DIR=${LBDEM_DATA_DIR:-$here/out/service}
mkdir -p "$LBDEM_DATA_DIR"

pids=()
stop() {
    trap - INT TERM EXIT
    for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
    for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
}
trap stop INT TERM EXIT

if [ -z "${LBDEM_REDIS_URL:-}" ]; then
    redis_port=${REDIS_PORT:-6379}
    redis_dir=$LBDEM_DATA_DIR/redis
    mkdir -p "$redis_dir"
    redis-server --port "$redis_port" --bind 127.0.0.1 --dir "$redis_dir" \
        --appendonly yes --save "" --daemonize no &
    pids+=($!)
    export LBDEM_REDIS_URL=redis://127.0.0.1:$redis_port/0
    for _ in $(seq 50); do
        redis-cli -p "$redis_port" ping >/dev/null 2>&1 && break
        sleep 0.1
    done
fi
echo "serve: redis $LBDEM_REDIS_URL, data $LBDEM_DATA_DIR, API http://$host:$port/docs"

"$bin/celery" -A lbdem.worker worker --loglevel INFO --concurrency 1 \
    --queues "${LBDEM_QUEUE:-lbdem}" --hostname "worker@%h" &
pids+=($!)
"$bin/uvicorn" lbdem.api.main:app --host "$host" --port "$port" &
pids+=($!)

wait -n "${pids[@]}"
