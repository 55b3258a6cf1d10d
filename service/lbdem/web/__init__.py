"""The web page: Jinja2 templates and static files (served by lbdem.api.routes.ui)."""
