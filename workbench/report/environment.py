"""The report templates' jinja2 environment and the version stamped on every report."""

from __future__ import annotations

import jinja2

from .. import __version__

__all__ = ["ENVIRONMENT", "package_version"]

ENVIRONMENT = jinja2.Environment(
    loader=jinja2.PackageLoader("workbench.report", "templates"),
    autoescape=jinja2.select_autoescape(["html", "j2"]),
    undefined=jinja2.StrictUndefined,
)


def package_version() -> str:
    """The installed workbench's version (:data:`workbench.__version__`)."""
    return __version__
