"""jaxpick.promp (under construction)."""
