"""evolvers."""
