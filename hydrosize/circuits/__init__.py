"""Circuit models: component laws, the two circuits' right-hand side, parameter vectors."""

__all__ = []
