"""jaxpick.sim (under construction)."""
