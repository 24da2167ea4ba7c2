"""MJX-Warp executor of the physical plants: the same reaches as :func:`make_mjx_executor`,
stepped by MuJoCo Warp (``mujoco_warp``, the solver behind MJX's ``impl="warp"``).

MJX-JAX has static shapes: every step it builds every candidate contact and every joint-limit row
and solves densely in all dofs (``docs/benchmarks.md``, "MJX-JAX tuned against MuJoCo C"). MuJoCo
Warp keeps MuJoCo C's dynamic constraint set (only the active contacts and limits enter the solver,
up to ``nconmax`` / ``njmax`` a world) and runs N worlds in one set of Warp kernels. It is the copy
of ``mujoco_warp`` that ``mujoco-mjx`` 3.17.0 vendors (``mujoco.mjx.third_party.mujoco_warp``), with
``warp-lang`` 1.18.0 (the version of that package's ``[warp]`` extra). Neither is a dependency of
jaxpick: the backend is optional.

On a CUDA device one control step (``substeps`` physics steps, the touch-force and hinge-angle
reductions, the record of the arm angles) is captured once as a CUDA graph and replayed; on
Warp's CPU device it runs as plain launches (slow; for tests). Float32, like MJX.
"""

from __future__ import annotations

import dataclasses
import functools
import time

import numpy as np

from jaxpick.sim import _rollout

WARP_PIN = "warp-lang==1.18.0"
"""The ``warp-lang`` that ``mujoco-mjx`` 3.17.0's vendored ``mujoco_warp`` is built for."""


def import_warp():
  """``(warp, mujoco_warp)``; an ImportError with the one-line fix when warp is missing."""
  try:
    import warp as wp
    wp.config.quiet = True              # before mujoco_warp's import initialises Warp: no banner
    from mujoco.mjx.third_party import mujoco_warp as mjw
  except ImportError as e:
    raise ImportError(f"jaxpick.sim: backend 'warp' needs {WARP_PIN} "
                      f"(pip install '{WARP_PIN}'): {e}") from None
  return wp, mjw


def warp_available() -> bool:
  """True when ``warp`` and the vendored ``mujoco_warp`` import."""
  try:
    import_warp()
  except ImportError:
    return False
  return True


@dataclasses.dataclass(frozen=True)
class WarpOptions:
  """MuJoCo Warp settings (MuJoCo C keeps the model's own).

  Attributes:
    iterations: solver iterations (``opt.iterations``); None keeps the model's (100). Warp
      stops a world's solver at the model's tolerance, and a batch when all worlds stopped.
    ls_iterations: line-search iterations; None keeps the model's (50).
    solver: ``"newton"``, ``"cg"`` or None (the model's: Newton).
    nconmax: contacts allocated per world (a batch may hold ``nconmax * N`` in all).
    njmax: constraint rows allocated per world (active contacts + active joint limits).
  """
  iterations: int | None = None
  ls_iterations: int | None = None
  solver: str | None = None
  nconmax: int = 64
  njmax: int = 160

  def __post_init__(self):
    if self.solver not in (None, "newton", "cg"):
      raise ValueError(f"WarpOptions.solver must be 'newton', 'cg' or None, got {self.solver!r}")
    for f in ("iterations", "ls_iterations", "nconmax", "njmax"):
      v = getattr(self, f)
      if v is not None and v < 1:
        raise ValueError(f"WarpOptions.{f} must be >= 1, got {v}")


REFERENCE_WARP = WarpOptions()
"""The model's own solver settings (Newton, 100 iterations, 50 line-search iterations)."""


@functools.lru_cache(maxsize=1)
def _kernels():
  wp, _ = import_warp()

  @wp.kernel(enable_backward=False)
  def set_ctrl(ctrl_all: wp.array3d(dtype=float), counter: wp.array(dtype=int),
               ctrl: wp.array2d(dtype=float)):
    w, u = wp.tid()
    ctrl[w, u] = ctrl_all[counter[0], w, u]

  @wp.kernel(enable_backward=False)
  def accumulate(qpos: wp.array2d(dtype=float), sensordata: wp.array2d(dtype=float),
                 qadr: wp.array(dtype=int), sadr: wp.array(dtype=int),
                 qmax: wp.array2d(dtype=float), qmin: wp.array2d(dtype=float),
                 fmax: wp.array2d(dtype=float)):
    w, i = wp.tid()
    if i < qadr.shape[0]:
      v = qpos[w, qadr[i]]
      qmax[w, i] = wp.max(qmax[w, i], v)
      qmin[w, i] = wp.min(qmin[w, i], v)
    if i < sadr.shape[0]:
      fmax[w, i] = wp.max(fmax[w, i], sensordata[w, sadr[i]])

  @wp.kernel(enable_backward=False)
  def advance(counter: wp.array(dtype=int), nacon: wp.array(dtype=int),
              nefc: wp.array(dtype=int), peak: wp.array(dtype=int)):
    w = wp.tid()
    wp.atomic_max(peak, 1, nefc[w])
    if w == 0:
      counter[0] = counter[0] + 1
      wp.atomic_max(peak, 0, nacon[0])

  @wp.kernel(enable_backward=False)
  def record(counter: wp.array(dtype=int), substeps: int, qpos: wp.array2d(dtype=float),
             fmax: wp.array2d(dtype=float), q_out: wp.array3d(dtype=float),
             f_out: wp.array3d(dtype=float)):
    w, i = wp.tid()
    k = counter[0] // substeps
    if i < 7:
      q_out[k, w, i] = qpos[w, i]
    if i < fmax.shape[1]:
      f_out[k, w, i] = fmax[w, i]
      fmax[w, i] = 0.0

  return set_ctrl, accumulate, advance, record


def _model_for(sim, options: WarpOptions):
  """The MuJoCo model that Warp runs (a copy; the C backend keeps ``sim.model``)."""
  import mujoco

  from jaxpick.sim._physics import apply_solver_options
  return apply_solver_options(mujoco.MjModel.from_xml_string(sim.xml), options)


def _assign(arr, value) -> None:
  """Writes ``value`` (broadcast) into a Warp model array of any leading batch shape."""
  host = arr.numpy()
  host[...] = np.asarray(value, host.dtype)
  arr.assign(host)


def make_warp_executor(sim, options: WarpOptions | None = None, *, device: str | None = None,
                       capture: bool = True, log_compiles: bool = False):
  """The batched MuJoCo Warp executor of a plant, with the signature and results of
  :func:`jaxpick.sim.make_mjx_executor`: ``(traj (N, T, 7), qpos_spring (nq,), geom_pos
  (ngeom, 3), site_pos (nsite, 3), rest (npq,)) -> (q_arm (N, T, 7), force (N, T, n),
  plant_q_max (N, npq), plant_q_min (N, npq), q_final (N, nq))`` as NumPy float32 arrays.

  The returned function keeps its device buffers and captured graph per batch size N (the
  first call of a size compiles the Warp kernels, which are cached on disk by Warp) and takes
  ``timing=dict`` (keyword): ``"sim_s"`` the device run alone (uploaded inputs to results
  ready), ``"call_s"`` with the host preparation, upload and download, ``"peak_contacts"``
  (largest contact count of the batch at any step) and ``"peak_rows"`` (largest constraint
  row count of one world).

  Args:
    sim: the compiled plant (:func:`jaxpick.sim.make_plant_sim`).
    options: :class:`WarpOptions`; None: :data:`REFERENCE_WARP`.
    device: a Warp device (``"cuda:0"``, ``"cpu"``); None: Warp's default.
    capture: on a CUDA device, replay one captured control step as a CUDA graph (else plain
      launches, as on the CPU).
    log_compiles: leave Warp's one line per compiled module on (``warp.config.log_level``
      INFO, Warp's default); False sets it to WARNING, so the library prints nothing.

  Raises:
    ImportError: warp or the vendored mujoco_warp is missing (one line naming the pin).
    RuntimeError (from the call): the contacts or constraint rows overflowed ``nconmax`` /
      ``njmax`` (the results would be wrong).
  """
  wp, mjw = import_warp()
  options = REFERENCE_WARP if options is None else options
  wp.config.quiet = True
  wp.config.log_level = wp.LOG_INFO if log_compiles else wp.LOG_WARNING
  wp.config.enable_backward = False      # never differentiated: half the kernels to compile
  wp.init()
  dev = wp.get_device(device)
  set_ctrl, accumulate, advance, record = _kernels()
  mjm = _model_for(sim, options)
  ff = _rollout.feedforward_gain(sim.model)
  s = int(sim.substeps)
  with wp.ScopedDevice(dev):
    m = mjw.put_model(mjm)
    qadr = wp.array(np.asarray(sim.plant_qadr, np.int32), dtype=int)
    sadr = wp.array(np.asarray(sim.sensor_adr, np.int32), dtype=int)
  npq, ns = len(sim.plant_qadr), len(sim.sensor_adr)
  cache: dict[tuple[int, int], dict] = {}

  def buffers(n, t):
    b = cache.get((n, t))
    if b is not None:
      return b
    with wp.ScopedDevice(dev):
      d = mjw.make_data(mjm, nworld=n, nconmax=options.nconmax, njmax=options.njmax)
      b = {"d": d, "ctrl": wp.zeros(((t - 1) * s, n, mjm.nu), dtype=float),
           "counter": wp.zeros(1, dtype=int), "peak": wp.zeros(2, dtype=int),
           "qmax": wp.zeros((n, npq), dtype=float), "qmin": wp.zeros((n, npq), dtype=float),
           "fmax": wp.zeros((n, ns), dtype=float), "q_out": wp.zeros((t, n, 7), dtype=float),
           "f_out": wp.zeros((t, n, ns), dtype=float), "graph": None}
    cache[(n, t)] = b
    return b

  def control_step(b, n):
    d = b["d"]
    for _ in range(s):
      wp.launch(set_ctrl, dim=(n, mjm.nu), inputs=[b["ctrl"], b["counter"], d.ctrl])
      mjw.step(m, d)
      wp.launch(accumulate, dim=(n, max(npq, ns)),
                inputs=[d.qpos, d.sensordata, qadr, sadr, b["qmax"], b["qmin"], b["fmax"]])
      wp.launch(advance, dim=n, inputs=[b["counter"], d.nacon, d.nefc, b["peak"]])
    wp.launch(record, dim=(n, max(7, ns)),
              inputs=[b["counter"], s, d.qpos, b["fmax"], b["q_out"], b["f_out"]])

  def run(traj, qpos_spring, geom_pos, site_pos, rest, *, timing: dict | None = None):
    t_call = time.perf_counter()
    traj = np.asarray(traj, np.float64)
    n, t, _ = traj.shape
    rest = np.asarray(rest, np.float32)
    with wp.ScopedDevice(dev):
      _assign(m.qpos_spring, qpos_spring)
      _assign(m.geom_pos, geom_pos)
      _assign(m.site_pos, site_pos)
      b = buffers(n, t)
      d = b["d"]
      qpos0 = np.repeat(np.asarray(mjm.qpos0, np.float32)[None], n, 0)
      qpos0[:, :7] = traj[:, 0]
      qpos0[:, np.asarray(sim.plant_qadr)] = rest
      ctrl = _rollout.control_targets(traj, s, ff).astype(np.float32).transpose(1, 0, 2)
      mjw.reset_data(m, d)
      d.qpos.assign(qpos0)
      d.ctrl.assign(traj[:, 0].astype(np.float32))
      b["ctrl"].assign(np.ascontiguousarray(ctrl))
      b["counter"].zero_()
      b["peak"].zero_()
      b["fmax"].zero_()
      b["qmax"].assign(np.repeat(rest[None], n, 0))
      b["qmin"].assign(np.repeat(rest[None], n, 0))
      wp.synchronize_device(dev)
      t0 = time.perf_counter()
      if dev.is_cuda and capture:
        if b["graph"] is None:
          # The first control step runs uncaptured (compiles every kernel), then the state is
          # reset and one control step is captured.
          control_step(b, n)
          wp.synchronize_device(dev)
          mjw.reset_data(m, d)
          d.qpos.assign(qpos0)
          d.ctrl.assign(traj[:, 0].astype(np.float32))
          b["counter"].zero_()
          b["peak"].zero_()
          b["fmax"].zero_()
          b["qmax"].assign(np.repeat(rest[None], n, 0))
          b["qmin"].assign(np.repeat(rest[None], n, 0))
          with wp.ScopedCapture(dev) as cap:
            control_step(b, n)
          b["graph"] = cap.graph
          wp.synchronize_device(dev)
          t0 = time.perf_counter()
        for _ in range(t - 1):
          wp.capture_launch(b["graph"])
      else:
        for _ in range(t - 1):
          control_step(b, n)
      wp.synchronize_device(dev)
      sim_s = time.perf_counter() - t0
      peak = b["peak"].numpy()
      q = b["q_out"].numpy().transpose(1, 0, 2).copy()
      f = b["f_out"].numpy().transpose(1, 0, 2).copy()
      qmax, qmin, qfin = b["qmax"].numpy(), b["qmin"].numpy(), d.qpos.numpy()
    if peak[0] >= d.naconmax or peak[1] > options.njmax:
      raise RuntimeError(f"jaxpick.sim: MuJoCo Warp overflowed its buffers (peak {peak[0]} "
                         f"contacts of {d.naconmax}, {peak[1]} rows of {options.njmax} a "
                         f"world): raise WarpOptions.nconmax / njmax")
    q[:, 0] = traj[:, 0]
    f[:, 0] = 0.0
    if timing is not None:
      timing.update(sim_s=sim_s, call_s=time.perf_counter() - t_call,
                    peak_contacts=int(peak[0]), peak_rows=int(peak[1]))
    return q, f, qmax, qmin, qfin

  run.jaxpick_backend = "warp"   # sim.execute tells it from an MJX executor by this
  return run
