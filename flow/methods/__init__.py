"""Macro-placement methods: a small registry (`flow methods` lists it)."""

from flow.methods.base import MacroMethod, MethodResult
from flow.methods.registry import get_method, list_methods, register

__all__ = ["MacroMethod", "MethodResult", "get_method", "list_methods", "register"]
