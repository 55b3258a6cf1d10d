"""The Celery worker: ``celery -A lbdem.worker worker``."""

from .celery import app

__all__ = ["app"]
