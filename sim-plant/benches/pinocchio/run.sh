#!/usr/bin/env bash
# Builds and runs the Pinocchio reference benchmark against the pip-installed Pinocchio 4.1.0
# (`pip install pin==4.1.0 cmeel-eigen`; PYTHON names the interpreter, default python3).
# Usage: run.sh [ROBOT.urdf...] (default: exo4, general5, the UR5 and the xArm7 of tests/data).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
python="${PYTHON:-python3}"
prefix="$("$python" -c 'import site; print(site.getsitepackages()[0])')/cmeel.prefix"
out="${TMPDIR:-/tmp}/bench_pinocchio"
g++ -O3 -DNDEBUG -std=c++17 \
  -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_FUSION_INVOKE_MAX_ARITY=12 "$here/bench_pinocchio.cpp" -o "$out" \
  -I"$prefix/include" -I"$prefix/include/eigen3" -L"$prefix/lib" -Wl,-rpath,"$prefix/lib" \
  -lpinocchio_default -lboost_serialization -lboost_filesystem
robots=("$@")
if [ ${#robots[@]} -eq 0 ]; then
  data="$here/../../tests/data"
  robots=("$data/exo4.urdf" "$data/general5.urdf" "$data/robots/ur5/ur5_robot.urdf" "$data/robots/xarm7/xarm7.urdf")
fi
for r in "${robots[@]}"; do
  bin="$out-$(basename "$r" .urdf).bin"
  "$python" -c 'import sys, pinocchio as pin; pin.buildModelFromUrdf(sys.argv[1]).saveToBinary(sys.argv[2])' "$r" "$bin"
  "$out" "$bin"
done
