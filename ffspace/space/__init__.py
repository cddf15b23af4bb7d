"""ffspace.space."""
