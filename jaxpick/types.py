"""Type aliases shared across jaxpick."""

from typing import Any

import jax
import numpy as np

PRNGKey = jax.Array
Array = jax.Array
Params = Any  # a pytree of arrays (flax variables["params"])
PyTree = Any
ArrayLike = jax.Array | np.ndarray | float | int
