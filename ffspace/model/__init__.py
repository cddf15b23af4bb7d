"""ffspace.model."""
