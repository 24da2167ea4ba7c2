"""jaxpick.graphs (under construction)."""
