"""jaxpick.train (under construction)."""
