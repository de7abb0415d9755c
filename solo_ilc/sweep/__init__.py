"""solo-ilc sweep: many in-process learning runs over gains, scenarios and seeds."""
