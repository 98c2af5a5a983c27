"""environments/arena."""
