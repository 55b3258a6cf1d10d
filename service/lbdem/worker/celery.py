"""The one Celery app (Redis broker), set up for long jobs that must never be lost."""

from __future__ import annotations

from celery import Celery

from ..config import settings

app = Celery("lbdem.worker", broker=settings.redis_url, include=["lbdem.worker.tasks"])
app.conf.update(
    # A job's message is acknowledged only when the job has ended; a worker process that dies
    # mid-job puts its message back on the queue.
    task_acks_late=True,
    task_reject_on_worker_lost=True,
    # One job at a time per worker process, and nothing reserved behind it.
    worker_prefetch_multiplier=1,
    worker_concurrency=1,
    # Redis hands an unacknowledged message out again only after this long: longer than the
    # longest job may run. The lease in Redis (lbdem.jobs) keeps a job from running twice.
    broker_transport_options={"visibility_timeout": settings.broker_visibility_timeout},
    broker_connection_retry_on_startup=True,
    worker_cancel_long_running_tasks_on_connection_loss=False,
    task_default_queue=settings.queue,
    task_serializer="json",
    accept_content=["json"],
    task_ignore_result=True,
    result_backend=None,
    worker_send_task_events=False,
)
