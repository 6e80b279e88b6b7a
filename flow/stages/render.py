"""Render the per-stage parameter JSON, the tables and the HTML report from jinja2 templates shipped in the package."""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources

import jinja2

from flow.stages.manifest import _default


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    env = jinja2.Environment(undefined=jinja2.StrictUndefined, keep_trailing_newline=True, autoescape=False)
    env.filters["j"] = lambda v: json.dumps(v, sort_keys=True, default=_default)
    return env


@lru_cache(maxsize=1)
def html_environment() -> jinja2.Environment:
    """For HTML templates: autoescaped, block tags trimmed."""
    env = jinja2.Environment(undefined=jinja2.StrictUndefined, autoescape=True, trim_blocks=True, lstrip_blocks=True)
    env.filters["num"] = _num
    return env


def _num(v, digits: int = 0) -> str:
    """A number with thousands separators, `-` for None or NaN."""
    if v is None or v != v:
        return "-"
    return f"{float(v):,.{digits}f}"


def template_text(name: str) -> str:
    return resources.files("flow").joinpath("templates", name).read_text()


def render(name: str, **context) -> str:
    return environment().from_string(template_text(name)).render(**context)


def render_html(name: str, **context) -> str:
    return html_environment().from_string(template_text(name)).render(**context)


def render_json(name: str, **context) -> str:
    """A JSON template rendered, checked to parse, and pretty-printed."""
    text = render(name, **context)
    try:
        obj = json.loads(text)
    except ValueError as exc:  # a template bug, not user input
        raise RuntimeError(f"template {name} rendered invalid JSON: {exc}") from exc
    return json.dumps(obj, indent=2, sort_keys=False) + "\n"
