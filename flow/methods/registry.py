"""Method registry: built-in names resolved lazily, `pl:PATH` files, and `register()` for plug-ins."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path

from flow.errors import FlowError
from flow.methods.base import MacroMethod

# name -> ("module:attribute", one-line description); modules are imported only when the method is used.
# This table is the ONE place where the flow refers to the macrodiff package.
BUILTIN: dict[str, tuple[str, str]] = {
    "initial": ("flow.methods.baselines:InitialMethod", "the design's own .pl macro positions (sanity baseline)"),
    "random": ("flow.methods.baselines:RandomMethod", "seeded uniform macro positions inside the core (baseline)"),
    "dreamplace-mixed": (
        "flow.methods.mixed:MixedMethod",
        "one mixed-size placement run (macros and cells together; DREAMPlace when installed, else built-in)",
    ),
    "mixed-macros": (
        "flow.methods.mixed:MixedMacrosMethod",
        "the macros of a mixed-size placement run; the flow legalizes them and places the cells again",
    ),
    "macrodiff": ("macrodiff.method:MacroDiffMethod",
                  "MacroDiff+ sampling, then a mixed-size placement warm-started at the sample; best of 2 (options: "
                  "ckpt, candidates, ...)"),
    "macrodiff-paper": ("macrodiff.method:MacroDiffPaperMethod",
                        "MacroDiff+ with the paper's guidance (HPWL + overlap of the macros only)"),
    "guidance-only": ("macrodiff.method:GuidanceOnlyMethod",
                      "macrodiff's placement alone from the core centre, no model, best of 2 (the model's control)"),
}
VARIANT_SEP = "@"  # `macrodiff-paper@overlap`: a variant of a method, with its own runs folder
PL_DESCRIPTION = "pl:PATH  macros from a placement file (Bookshelf lower-left or MaskPlace/WireMask 'name x y' centres)"

_registered: dict[str, tuple[Callable[[], MacroMethod], str]] = {}


def register(name: str, factory: Callable[[], MacroMethod], description: str = "") -> None:
    """Add (or replace) a method; `factory()` builds it."""
    if not name or name.startswith("pl:") or "/" in name or VARIANT_SEP in name:
        raise FlowError(f"invalid method name {name!r}")
    _registered[name] = (factory, description)


def _load(target: str, name: str) -> Callable[[], MacroMethod]:
    module, attr = target.split(":")
    try:
        return getattr(importlib.import_module(module), attr)
    except ImportError as exc:
        raise FlowError(f"method {name!r} is not available: cannot import {target} ({exc})") from exc
    except AttributeError as exc:
        raise FlowError(f"method {name!r} is not available: {target} has no {attr!r}") from exc


def split_variant(name: str) -> tuple[str, str | None]:
    """`macrodiff-paper@overlap` -> ("macrodiff-paper", "overlap"). A variant is the method run with other
    options (RunConfig.options, ckpt) in its own folder `<design>/<method>@<tag>/`; `pl:` names have none."""
    if name.startswith("pl:") or VARIANT_SEP not in name:
        return name, None
    base, tag = name.split(VARIANT_SEP, 1)
    if not base or not tag or "/" in tag:
        raise FlowError(f"invalid method variant {name!r} (expected METHOD{VARIANT_SEP}TAG)")
    return base, tag


def get_method(name: str) -> MacroMethod:
    """The method called `name` (`pl:PATH` for a placement file; `METHOD@TAG` is METHOD)."""
    name, _ = split_variant(name)
    if name.startswith("pl:"):
        from flow.methods.from_pl import FromPlMethod

        return FromPlMethod(Path(name[3:]))
    if name in _registered:
        return _registered[name][0]()
    if name in BUILTIN:
        return _load(BUILTIN[name][0], name)()
    known = ", ".join(sorted({*BUILTIN, *_registered})) + ", pl:PATH"
    raise FlowError(f"unknown method {name!r} (known: {known})")


def list_methods() -> list[tuple[str, str]]:
    """(name, description) of every method, without importing any of them."""
    rows = {k: v[1] for k, v in BUILTIN.items()}
    rows.update({k: v[1] for k, v in _registered.items()})
    return sorted(rows.items()) + [("pl:PATH", PL_DESCRIPTION.split("  ", 1)[1])]


def method_slug(name: str) -> str:
    """A folder name for a method (`pl:dir/res.pl` -> `pl-res`)."""
    if name.startswith("pl:"):
        return "pl-" + Path(name[3:]).stem
    return name
