"""One core per worker (jaxpick._affinity): cores claimed once each, workers pinned apart."""

import os

import pytest

from jaxpick import _affinity, experiments

pytestmark = pytest.mark.skipif(not hasattr(os, "sched_setaffinity"),
                                reason="no sched_setaffinity on this platform")


def test_each_core_is_claimed_once_until_its_holder_lets_go(tmp_path):
  first = _affinity.claim_core({3, 5}, tmp_path)
  second = _affinity.claim_core({3, 5}, tmp_path)
  assert (first, second) == (3, 5)
  assert _affinity.claim_core({3, 5}, tmp_path) is None      # both held
  held = _affinity._held.pop()                               # the holder of core 5 ends
  held.close()
  assert _affinity.claim_core({3, 5}, tmp_path) == 5
  _affinity._held.pop().close()
  _affinity._held.pop().close()


def _affinity_of_every_thread():
  return sorted({frozenset(os.sched_getaffinity(int(t))) for t in os.listdir("/proc/self/task")},
                key=sorted)


@pytest.mark.xdist_group("dask")
def test_embedded_workers_run_on_cores_of_their_own(tmp_path, monkeypatch):
  if len(os.sched_getaffinity(0)) < 2:
    pytest.skip("needs 2 cores")
  monkeypatch.setenv("JAXPICK_CORE_LOCKS", str(tmp_path))
  with experiments.cluster_client(2) as client:
    seen = client.run(_affinity_of_every_thread)
  cores = [masks for masks in seen.values()]
  assert all(len(m) == 1 and len(m[0]) == 1 for m in cores), seen   # every thread, one core
  assert len({m[0] for m in cores}) == 2, seen                       # and not the same one


@pytest.mark.xdist_group("dask")
def test_pinning_can_be_turned_off(tmp_path, monkeypatch):
  if len(os.sched_getaffinity(0)) < 2:
    pytest.skip("needs 2 cores")
  monkeypatch.setenv("JAXPICK_CORE_LOCKS", str(tmp_path))
  monkeypatch.setenv("JAXPICK_PIN", "0")
  allowed = frozenset(os.sched_getaffinity(0))
  with experiments.cluster_client(1) as client:
    seen = client.run(_affinity_of_every_thread)
  assert list(seen.values()) == [[allowed]]
