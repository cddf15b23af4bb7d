"""ffspace.dynamics."""
