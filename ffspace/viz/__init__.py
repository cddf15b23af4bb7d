"""ffspace.viz."""
