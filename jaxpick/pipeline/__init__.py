"""jaxpick.pipeline (under construction)."""
