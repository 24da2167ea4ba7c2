"""Importing PyTorch Geometric ``GATConv`` weights (the source's released models).

The source's scheduler (``model.py`` of chiarabigi/strawberry_picking_order_prediction) is
``conv1 = GATConv(F, 8, heads=5, edge_dim=1)``, ReLU, dropout, ``conv2 = GATConv(40, 1,
heads=5, concat=False, edge_dim=1)``, ``linear = Linear(1, 1, bias=False)``: exactly
:class:`jaxpick.models.GATScheduler` with ``hp=SOURCE_HPARAMS`` (head "first", hidden 8, 5 heads).

torch is needed only to read ``.pth`` files (:func:`load_pyg_checkpoint`); the conversion
itself takes any mapping of names to arrays.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import jax.numpy as jnp
import numpy as np


def _np(a) -> np.ndarray:
  if hasattr(a, "detach"):  # a torch tensor
    a = a.detach().cpu().numpy()
  return np.asarray(a, np.float32)


def gatconv_params(state: Mapping, prefix: str) -> dict:
  """jaxpick :class:`GATConv` parameters from one PyG ``GATConv``'s state-dict entries.

  Accepts both layouts: ``lin.weight`` (torch_geometric >= 2.5) and ``lin_src.weight`` /
  ``lin_dst.weight`` (older releases; they must be equal, i.e. a non-bipartite layer).

  Raises:
    ValueError: missing keys, bipartite weights or inconsistent shapes (naming the key).
  """
  def get(name):
    k = prefix + name
    if k not in state:
      raise ValueError(f"PyG state dict: missing {k!r} (have {sorted(state)[:12]}...)")
    return _np(state[k])

  if prefix + "lin.weight" in state:
    w = get("lin.weight")
  else:
    w, wd = get("lin_src.weight"), get("lin_dst.weight")
    if w.shape != wd.shape or not np.array_equal(w, wd):
      raise ValueError(f"PyG state dict: {prefix}lin_src and {prefix}lin_dst differ: a "
                       "bipartite GATConv, which jaxpick's GATConv does not model")
  att_src = get("att_src")
  _, heads, channels = att_src.shape
  if w.shape[0] != heads * channels:
    raise ValueError(f"PyG state dict: {prefix}lin weight {w.shape} does not match "
                     f"{heads} heads x {channels} channels")
  p = {"lin": {"kernel": jnp.asarray(w.T)},
       "att_src": jnp.asarray(att_src[0]),
       "att_dst": jnp.asarray(get("att_dst")[0])}
  if prefix + "lin_edge.weight" in state:
    p["lin_edge"] = {"kernel": jnp.asarray(get("lin_edge.weight").T)}
    p["att_edge"] = jnp.asarray(get("att_edge")[0])
  if prefix + "bias" in state:
    p["bias"] = jnp.asarray(get("bias"))
  if prefix + "res.weight" in state:
    raise ValueError(f"PyG state dict: {prefix}res (residual GATConv) is not supported")
  return p


def scheduler_params_from_pyg(state: Mapping, num_layers: int = 2) -> dict:
  """:class:`GATScheduler` parameters (``head="first"``) from the source's state dict.

  Args:
    state: ``conv1.*``, ..., ``conv{num_layers}.*`` and ``linear.weight`` (torch tensors or
      arrays).
    num_layers: GAT layers.

  Returns:
    A params pytree for ``GATScheduler(hp=SOURCE_HPARAMS.replace(hidden=C1, heads=H))``.
  """
  params = {f"conv{i}": gatconv_params(state, f"conv{i}.") for i in range(1, num_layers + 1)}
  if "linear.weight" not in state:
    raise ValueError("PyG state dict: missing 'linear.weight'")
  params["linear"] = {"kernel": jnp.asarray(_np(state["linear.weight"]).T)}
  if "linear.bias" in state:
    raise ValueError("PyG state dict: 'linear.bias' present; the source's head has no bias")
  return params


def load_pyg_checkpoint(path: str | os.PathLike) -> dict:
  """Reads a PyG ``.pth`` state dict into NumPy arrays (needs torch).

  Raises:
    ImportError: torch is not installed (``pip install 'jaxpick[torch]'``).
    ValueError: the file is not a state dict.
  """
  try:
    import torch
  except ImportError as e:  # pragma: no cover - depends on the environment
    raise ImportError("reading .pth checkpoints needs torch: pip install 'jaxpick[torch]'") from e
  try:
    state = torch.load(os.fspath(path), map_location="cpu", weights_only=True)
  except Exception as e:
    raise ValueError(f"{path}: not a readable PyTorch checkpoint ({e})") from e
  if not isinstance(state, Mapping):
    raise ValueError(f"{path}: expected a state dict, got {type(state).__name__}")
  return {k: _np(v) for k, v in state.items()}
