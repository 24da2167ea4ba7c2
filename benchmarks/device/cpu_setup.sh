# Sourced by the CPU-only device scripts (experiments_scaling.sh, contention.sh) with D set to
# the carried folder (whl/, panda.tgz): installs the wheels into /tmp/site, unpacks the
# menagerie Panda, exports the environment (the working tree's jaxpick, CPU only, a JAX cache
# in /tmp) and writes the small demonstration set /tmp/demos.npz (not with DEMOS=0).
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
  --target /tmp/site $D/whl/*.whl || exit 1
mkdir -p /tmp/menag && tar xzf $D/panda.tgz -C /tmp/menag || exit 1
export PYTHONPATH=/tmp/site:$PWD JAX_PLATFORMS=cpu PYTHONUNBUFFERED=1
export JAXPICK_MENAGERIE=/tmp/menag JAXPICK_JAX_CACHE=/tmp/jaxcache
nproc; python3 -c "import jax, distributed, mujoco; print(jax.__version__, distributed.__version__, mujoco.__version__)"
[ "${DEMOS:-1}" = 0 ] || python3 -c "
import jax
from jaxpick import sim
sim.save_demos('/tmp/demos.npz', sim.make_demos(key=jax.random.key(0), n_per_target=4, n_berries=8))
print('demos written')" || exit 1
