"""Config dataclasses with a plain-dict round trip in which unknown keys are errors."""

from __future__ import annotations

from dataclasses import asdict, fields
from typing import ClassVar

from flow.errors import FlowError


class StrictConfig:
    """Mixin for a dataclass: `to_dict()` and `from_dict()`; `from_dict` rejects unknown keys with
    `error_type`, naming them as `what` (e.g. "placer parameter")."""

    what: ClassVar[str] = "config key"
    error_type: ClassVar[type[Exception]] = FlowError

    def to_dict(self) -> dict:
        return asdict(self)  # type: ignore[call-overload]

    @classmethod
    def from_dict(cls, data: dict):
        names = {f.name for f in fields(cls)}  # type: ignore[arg-type]
        bad = sorted(set(data) - names)
        if bad:
            raise cls.error_type(f"unknown {cls.what}(s): {', '.join(bad)} (known: {', '.join(sorted(names))})")
        return cls(**data)

    def check_types(self) -> None:
        """Each field whose default is a bool, int, float or str holds one (an int where a float is
        expected is fine); else `error_type` names the key and the value."""
        for f in fields(self):  # type: ignore[arg-type]
            want, v = type(f.default), getattr(self, f.name)
            if want not in (bool, int, float, str):
                continue
            if want is bool:
                ok = isinstance(v, bool)
            else:
                ok = isinstance(v, int | float if want is float else want) and not isinstance(v, bool)
            if not ok:
                raise self.error_type(f"{self.what} {f.name}: expected {want.__name__}, got {v!r}")
