# docker compose -f docker/compose.yaml up --build
# redis (broker, leases), the API on ${PORT:-8000}, one worker; the job folders live on the
# shared volume `jobs`, mounted at /data in both the API and the worker.
name: lbdem

x-service-env: &service-env
  LBDEM_REDIS_URL: redis://redis:6379/0
  LBDEM_DATA_DIR: /data
  LBDEM_API_KEYS: ${LBDEM_API_KEYS:-}
  LBDEM_MAX_RANKS: ${LBDEM_MAX_RANKS:-4}

services:
  redis:
    image: redis:7-bookworm
    command: ["redis-server", "--appendonly", "yes", "--save", ""]
    volumes:
      - redis-data:/data
    restart: unless-stopped

  api:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: lbdem:latest
    command: ["uvicorn", "lbdem.api.main:app", "--host", "0.0.0.0", "--port", "8000"]
    environment: *service-env
    ports:
      - "${PORT:-8000}:8000"
    volumes:
      - jobs:/data
    depends_on:
      - redis
    restart: unless-stopped

  worker:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: lbdem:latest
    command:
      ["celery", "-A", "lbdem.worker", "worker", "--loglevel", "INFO",
       "--concurrency", "1", "--queues", "lbdem"]
    environment: *service-env
    volumes:
      - jobs:/data
    depends_on:
      - redis
    # mpirun and its ranks: shared memory, and an init that reaps orphaned processes.
    shm_size: 1gb
    init: true
    # A warm shutdown lets the running job stop (SIGTERM, checkpoint) before the kill.
    stop_grace_period: 2m
    restart: unless-stopped

volumes:
  jobs:
  redis-data:
