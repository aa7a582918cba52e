"""Three-axis slews of a flexible spacecraft with a reaction-wheel cluster (docs/three_axis.md)."""

from .plant import FlexibleSpacecraft3

__all__ = ["FlexibleSpacecraft3"]
