"""meshcat front end (issue 4)."""
