"""Progress reporting: a tqdm bar on a terminal, plain log lines when output is piped.

Long loops (training epochs, ProMP report parts, dataset writing) report through
:func:`progress`. On a terminal (``sys.stderr.isatty()``) it draws a tqdm bar; otherwise
(a pipe, a CI log, a file) it logs one plain line per update on the ``jaxpick`` logger, so
logs hold no carriage returns or bar fragments. The command-line tools route that logger to
stderr (:func:`jaxpick.cli.setup_logging`).
"""

from __future__ import annotations

import logging
import sys
import time

log = logging.getLogger("jaxpick")


def is_terminal(stream=None) -> bool:
  """Whether ``stream`` (default ``sys.stderr``) is an interactive terminal."""
  stream = sys.stderr if stream is None else stream
  try:
    return bool(stream.isatty())
  except (AttributeError, ValueError):
    return False


class _Lines:
  """The piped stand-in of a tqdm bar: ``desc: n/total [postfix]`` lines on the logger."""

  def __init__(self, total, initial, desc, unit, min_interval):
    self.total, self.n, self.desc, self.unit = total, initial, desc, unit
    self.postfix = ""
    self.min_interval = min_interval
    self._last = -float("inf")

  def set_postfix(self, **kw):
    self.postfix = ", ".join(f"{k} {v}" for k, v in kw.items())

  def update(self, n: int = 1):
    self.n += n
    now = time.monotonic()
    if now - self._last >= self.min_interval or (self.total and self.n >= self.total):
      self._last = now
      tot = f"/{self.total}" if self.total else ""
      log.info("%s: %d%s %s%s", self.desc, self.n, tot, self.unit,
               f" ({self.postfix})" if self.postfix else "")

  def close(self):
    pass


class _Off(_Lines):
  def update(self, n: int = 1):
    self.n += n


def progress(*, total: int | None, desc: str, unit: str = "it", initial: int = 0,
             enabled: bool = True, min_interval: float = 0.0):
  """A progress reporter with ``update(n)``, ``set_postfix(**kw)`` and ``close()``.

  Args:
    total: number of steps (None: unknown).
    desc: what is progressing (``"train GAT"``).
    unit: the step's name.
    initial: steps already done (a resumed run).
    enabled: False: report nothing.
    min_interval: seconds between piped lines (the last step is always reported).
  """
  if not enabled:
    return _Off(total, initial, desc, unit, min_interval)
  if is_terminal():
    from tqdm.auto import tqdm
    return tqdm(total=total, initial=initial, desc=desc, unit=unit, leave=False)
  return _Lines(total, initial, desc, unit, min_interval)
