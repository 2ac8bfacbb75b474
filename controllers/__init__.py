"""Controllers for the Pendubot (physical units, float64, no gymnasium)."""
