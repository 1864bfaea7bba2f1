#!/usr/bin/env bash
# Lays out everything the build and the tests need that is not a crate:
#   .deps/mujoco-3.17.0/{lib/libmujoco.so*, include/}   from PyPI's mujoco==3.17.0 wheel
#   .deps/gymnasium-1.4.0/assets/*.xml                 from PyPI's gymnasium==1.4.0 wheel
# Both wheels are pinned by SHA-256. Idempotent: a complete, verified layout is left alone.
# Also installs Debian's fonts-dejavu-core (for plots) and libegl1, libegl-mesa0, libgl1-mesa-dri
# (software OpenGL for MuJoCo's renderer) where apt-get is available and they are missing.
# With --mpi (for `cargo build -p rpsa-rl --features mpi`): also Debian's Open MPI (libopenmpi-dev,
# openmpi-bin) and libclang-dev (the mpi crate's bindings are generated at build time), if missing.
set -euo pipefail
want_mpi=0
for arg in "$@"; do
  case "$arg" in
    --mpi) want_mpi=1 ;;
    *) echo "[setup] unknown argument: $arg (allowed: --mpi)" >&2; exit 2 ;;
  esac
done
root=$(cd "$(dirname "$0")/.." && pwd)
deps="$root/.deps"
wheels="$deps/wheels"
mkdir -p "$wheels"

MUJOCO_VERSION=3.17.0
MUJOCO_WHEEL=mujoco-3.17.0-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl
MUJOCO_SHA256=d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874
GYM_VERSION=1.4.0
GYM_WHEEL=gymnasium-1.4.0-py3-none-any.whl
GYM_SHA256=1cb947c59e7c72d8eabb2c2274c00cd20948e69f8452a9ef4092223be24fdf0e

say() { echo "[setup] $*" >&2; }
pip_cmd() {
  if command -v pip3 >/dev/null 2>&1; then pip3 "$@"; else python3 -m pip "$@"; fi
}

fetch_wheel() { # name==version wheel-file sha256
  local spec=$1 file=$2 sha=$3
  if [ -f "$wheels/$file" ] && echo "$sha  $wheels/$file" | sha256sum -c --status; then
    return 0
  fi
  say "downloading $spec from PyPI"
  rm -f "$wheels/$file"
  pip_cmd download --quiet --no-deps --only-binary=:all: \
    --platform manylinux_2_28_x86_64 --python-version 3.11 --implementation cp \
    -d "$wheels" "$spec"
  if [ ! -f "$wheels/$file" ]; then
    say "error: pip did not produce $file"; exit 1
  fi
  if ! echo "$sha  $wheels/$file" | sha256sum -c --status; then
    say "error: SHA-256 of $file does not match the pinned $sha"; rm -f "$wheels/$file"; exit 1
  fi
}

extract() { # wheel-file member-prefix dest strip-prefix
  python3 - "$@" <<'PY'
import os, sys, zipfile, shutil
wheel, prefix, dest, strip = sys.argv[1:5]
with zipfile.ZipFile(wheel) as z:
    for info in z.infolist():
        name = info.filename
        if not name.startswith(prefix) or name.endswith('/'):
            continue
        out = os.path.join(dest, name[len(strip):])
        os.makedirs(os.path.dirname(out), exist_ok=True)
        tmp = out + '.tmp'
        with z.open(info) as src, open(tmp, 'wb') as dst:
            shutil.copyfileobj(src, dst)
        os.replace(tmp, out)
PY
}

# --- MuJoCo ------------------------------------------------------------------
mj="$deps/mujoco-$MUJOCO_VERSION"
stamp="$mj/.complete-$MUJOCO_SHA256"
if [ ! -f "$stamp" ] || [ ! -f "$mj/lib/libmujoco.so.$MUJOCO_VERSION" ]; then
  fetch_wheel "mujoco==$MUJOCO_VERSION" "$MUJOCO_WHEEL" "$MUJOCO_SHA256"
  rm -rf "$mj.partial"; mkdir -p "$mj.partial/lib"
  extract "$wheels/$MUJOCO_WHEEL" "mujoco/libmujoco.so.$MUJOCO_VERSION" "$mj.partial/lib" "mujoco/"
  extract "$wheels/$MUJOCO_WHEEL" "mujoco/include/mujoco/" "$mj.partial/include" "mujoco/include/"
  ln -sf "libmujoco.so.$MUJOCO_VERSION" "$mj.partial/lib/libmujoco.so"
  touch "$mj.partial/.complete-$MUJOCO_SHA256"
  rm -rf "$mj"; mv "$mj.partial" "$mj"
  say "MuJoCo $MUJOCO_VERSION laid out in $mj"
fi

# --- Gymnasium MJCF assets ------------------------------------------------------
gym="$deps/gymnasium-$GYM_VERSION"
gstamp="$gym/.complete-$GYM_SHA256"
if [ ! -f "$gstamp" ]; then
  fetch_wheel "gymnasium==$GYM_VERSION" "$GYM_WHEEL" "$GYM_SHA256"
  rm -rf "$gym.partial"; mkdir -p "$gym.partial/assets"
  extract "$wheels/$GYM_WHEEL" "gymnasium/envs/mujoco/assets/" "$gym.partial/assets" "gymnasium/envs/mujoco/assets/"
  # A manifest of the assets' hashes, checked by the Rust side at load time.
  (cd "$gym.partial/assets" && sha256sum -- *.xml > ../assets.sha256)
  touch "$gym.partial/.complete-$GYM_SHA256"
  rm -rf "$gym"; mv "$gym.partial" "$gym"
  say "Gymnasium $GYM_VERSION assets laid out in $gym/assets"
fi

# --- Fonts for plots (fontconfig) --------------------------------------------------
if ! fc-list 2>/dev/null | grep -qi dejavu; then
  if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
    say "installing fonts-dejavu-core and fontconfig (for plot text)"
    (apt-get install -y -qq fonts-dejavu-core fontconfig >/dev/null 2>&1 || \
      (apt-get update -qq >/dev/null 2>&1 && apt-get install -y -qq fonts-dejavu-core fontconfig >/dev/null 2>&1)) || \
      say "warning: could not install fonts-dejavu-core; plots will fail to draw text"
  else
    say "warning: no DejaVu font found; install fonts-dejavu-core for plot text"
  fi
fi

# --- OpenGL for MuJoCo's offscreen renderer (rpsa.make(..., render_mode="rgb_array")) ---
# Mesa's software EGL (MUJOCO_GL=egl, which scripts/test_py.sh sets): libEGL, Mesa's EGL
# vendor library and its llvmpipe driver. The render tests need it.
if ! ldconfig -p 2>/dev/null | grep -q 'libEGL_mesa\.so' || ! ls /usr/lib/*/dri/swrast_dri.so >/dev/null 2>&1; then
  if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
    say "installing libegl1, libegl-mesa0 and libgl1-mesa-dri (software OpenGL for MuJoCo's renderer)"
    (DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null 2>&1 || \
      (apt-get update -qq >/dev/null 2>&1 && \
       DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null 2>&1)) || \
      say "warning: could not install libegl1, libegl-mesa0, libgl1-mesa-dri; render_mode='rgb_array' needs them"
  else
    say "warning: no Mesa EGL found; install libegl1 libegl-mesa0 libgl1-mesa-dri for render_mode='rgb_array'"
  fi
fi

# --- MPI (only with --mpi) ------------------------------------------------------------
if [ "$want_mpi" = 1 ]; then
  if command -v mpicc >/dev/null 2>&1 && command -v mpirun >/dev/null 2>&1 && \
     ls /usr/lib/llvm-*/lib/libclang*.so* >/dev/null 2>&1; then
    :
  elif command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
    say "installing Open MPI (libopenmpi-dev, openmpi-bin) and libclang-dev for the mpi feature"
    (apt-get install -y -qq libopenmpi-dev openmpi-bin libclang-dev >/dev/null 2>&1 || \
      (apt-get update -qq >/dev/null 2>&1 && \
       DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libopenmpi-dev openmpi-bin libclang-dev >/dev/null 2>&1)) || \
      { say "error: could not install Open MPI and libclang-dev with apt-get"; exit 1; }
  else
    say "error: --mpi needs an MPI (Open MPI or MPICH: mpicc, mpirun) and libclang; install them with your"
    say "       package manager, or load them (e.g. 'module load openmpi llvm') on a cluster"
    exit 1
  fi
  say "MPI: $(mpirun --version 2>/dev/null | head -1)"
fi
