#!/usr/bin/env bash
# Builds, on the development machine, the folder D that the CPU-only device scripts carry
# (cpu_setup.sh: experiments_scaling.sh, contention.sh, cluster_ladder.sh): D/whl with the
# Python 3.12 x86-64 wheels the GPU machine lacks, and D/panda.tgz, the menagerie Panda. From
# the root of the checkout that the device tool sends:
#   bash benchmarks/device/prepare_cpu_carry.sh [D]      (default .dev23; listed in
#   .git/info/exclude so that it travels only when a call names it in carry)
# About 25 MB. For cluster_ladder.sh, copy the last call's ladder/plants.jsonl and its
# .meta.json into D/ladder/ (and its jaxcache-*.tgz into D/) before the next call.
set -eu
D=${1:-.dev23}
mkdir -p "$D/whl" .git/info
grep -qx "/$D/" .git/info/exclude 2>/dev/null || echo "/$D/" >> .git/info/exclude
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 \
  --implementation cp --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 \
  --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 --platform manylinux1_x86_64 \
  -d "$D/whl" mujoco==4.0.1 mujoco-core==4.0.1 mujoco-mjx==3.17.0 jraph==0.0.6.dev0 \
  trimesh==5.2.5 dask==2026.11.0 distributed==2026.11.0 tornado==6.6.2 tblib==3.2.2 \
  zict==3.0.0 partd==1.4.2 locket==1.0.0
DATA=${JAXPICK_DATA:-../shared/data}
tar -czf "$D/panda.tgz" -C "$DATA/mujoco_menagerie" franka_emika_panda
du -sh "$D" && ls "$D/whl"
