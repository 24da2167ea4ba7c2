"""jaxpick.schedule (under construction)."""
