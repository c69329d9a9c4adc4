"""Examples of your own code plugged into hazard-search (run from the repository root)."""
