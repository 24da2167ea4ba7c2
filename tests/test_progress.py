"""Progress: a tqdm bar on a terminal only; plain log lines when the output is piped."""

import io
import logging

from jaxpick import _progress


class _TTY(io.StringIO):
  def isatty(self):
    return True


def test_piped_output_gets_plain_lines(monkeypatch, caplog):
  monkeypatch.setattr("sys.stderr", io.StringIO())
  with caplog.at_level(logging.INFO, logger="jaxpick"):
    bar = _progress.progress(total=3, desc="train GAT", unit="epoch", initial=1)
    bar.set_postfix(loss="0.5")
    bar.update(1)
    bar.update(1)
    bar.close()
  assert caplog.messages == ["train GAT: 2/3 epoch (loss 0.5)", "train GAT: 3/3 epoch (loss 0.5)"]


def test_min_interval_still_reports_the_last_step(monkeypatch, caplog):
  monkeypatch.setattr("sys.stderr", io.StringIO())
  with caplog.at_level(logging.INFO, logger="jaxpick"):
    bar = _progress.progress(total=50, desc="scenes", unit="scene", min_interval=3600)
    for _ in range(50):
      bar.update(1)
  assert caplog.messages == ["scenes: 1/50 scene", "scenes: 50/50 scene"]


def test_a_terminal_gets_a_tqdm_bar_and_disabled_reports_nothing(monkeypatch, caplog):
  from tqdm.auto import tqdm
  tty = _TTY()
  monkeypatch.setattr("sys.stderr", tty)
  bar = _progress.progress(total=2, desc="x")
  assert isinstance(bar, tqdm)
  bar.close()
  with caplog.at_level(logging.INFO, logger="jaxpick"):
    off = _progress.progress(total=2, desc="x", enabled=False)
    off.update(2)
  assert caplog.messages == [] and off.n == 2
