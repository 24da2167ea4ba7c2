"""jaxpick.models (under construction)."""
