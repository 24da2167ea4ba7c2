"""Reports: every plot, table and JSON/Markdown writer of jaxpick lives here.

The core packages (``data``, ``graphs``, ``models``, ``schedule``, ``promp``, ``sim``,
``train``, ``pipeline``, ``robot``, ``calib``) return data and never import this package or
matplotlib; the command-line layer (``jaxpick.cli``) calls a core function and hands its result
to a report here. Import a report module explicitly, e.g. ``from jaxpick.reports import
promp``: this ``__init__`` imports nothing, so ``import jaxpick`` stays free of matplotlib.
"""
