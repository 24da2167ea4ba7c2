# Sourced by the device scripts: installs the carried wheels (${WHEELS:-.whl}) into /tmp/site,
# sets up one single-threaded JAX-on-CPU + MuJoCo C process per core, the carried data
# (.gpudata), and writes runs/demos/demos.npz (make_demos, key 0). Sets N = cores.
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
  --target /tmp/site ${WHEELS:-.whl}/*.whl || exit 1
export PYTHONPATH=/tmp/site:$PWD JAX_PLATFORMS=cpu PYTHONUNBUFFERED=1
export JAXPICK_DATA=$PWD/.gpudata JAXPICK_MENAGERIE=$PWD/.gpudata/mujoco_menagerie
export XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
export OMP_NUM_THREADS=1
N=$(nproc)
python3 -c "
import jax, pathlib
from jaxpick import sim
pathlib.Path('runs/demos').mkdir(parents=True, exist_ok=True)
sim.save_demos('runs/demos/demos.npz', sim.make_demos(key=jax.random.key(0)))" || exit 1
