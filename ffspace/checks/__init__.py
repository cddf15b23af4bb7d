"""ffspace.checks."""
