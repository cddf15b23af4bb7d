"""ffspace.ocp."""
