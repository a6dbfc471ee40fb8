"""(under construction: filled in by the issue that introduces it)."""

__all__ = []
