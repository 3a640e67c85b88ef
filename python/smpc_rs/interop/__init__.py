"""Bridges to other control libraries (optional dependencies)."""
