#!/usr/bin/env bash
# Sets up the peer renderer for bench/peers/: Mitsuba 3 from PyPI in a
# private virtual environment (target/peers-venv), with Debian's libllvm19
# for its llvm_ad_rgb variant (LLVM 15 aborts). Then run, for example:
#   target/peers-venv/bin/python bench/peers/coverage.py --strands 120000
set -euo pipefail
cd "$(dirname "$0")/../.."
if ! ls /usr/lib/x86_64-linux-gnu/libLLVM.so.19* >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ]; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm19 >/dev/null
  else
    echo "bench/peers/setup.sh: needs Debian's libllvm19 (apt-get install libllvm19)" >&2
    exit 1
  fi
fi
venv=target/peers-venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check mitsuba numpy OpenEXR
"$venv/bin/python" -c "import mitsuba as mi; mi.set_variant('llvm_ad_rgb'); print('mitsuba', mi.__version__, 'llvm_ad_rgb ready')"
