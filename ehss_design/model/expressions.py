"""Expressions of t (temporary shim; replaced by the safe parser)."""

from ehss_design.model.scenarios import parse_expression

__all__ = ["parse_expression"]
