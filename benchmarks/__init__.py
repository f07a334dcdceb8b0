"""drillmc's benchmark suite (not part of the package; run from the repository root)."""
