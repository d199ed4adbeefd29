#!/usr/bin/env bash
# Renders the gallery: each real model (shaded as a fibre, its lights
# casting shadows) without renormalization and with RenormalizationFactor 6, and the snow scene, into docs/gallery/*.png. Needs ../shared beside
# the checkout and a release build (cargo build --release); the USD scene,
# Pixar's usd-core (scripts/test installs it in target/py-venv).
set -euo pipefail
cd "$(dirname "$0")/../.."
pelt=target/release/pelt
out=docs/gallery
# The USD scene needs a Python with usd-core and numpy: the test suite's
# environment (scripts/test builds it) unless PELT_PYTHON names another.
if [ -z "${PELT_PYTHON:-}" ] && [ -x target/py-venv/bin/python ]; then
  export PELT_PYTHON="$PWD/target/py-venv/bin/python"
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for scene in scenes/gallery/*.toml; do
  name=$(basename "$scene" .toml)
  "$pelt" render "$scene" -o "$tmp/$name.exr" --png "$out/$name.png" --quiet
  # Rendered with the factor, not recomposed: the shadows are renormalized
  # at render time (each light-view fragment standing for 6 hairs).
  "$pelt" render "$scene" -o "$tmp/$name-rf6.exr" --png "$out/$name-rf6.png" --renormalize 6 --quiet
  echo "$name"
done
# Particles and hair in one shot: snow at RF 1, renormalized to RF 10 (the
# fragment model), and the brute force with 10x the snow and the hair.
"$pelt" render scenes/snow.toml -o "$tmp/snow.exr" --png "$out/snow.png" --quiet
"$pelt" render scenes/snow.toml -o "$tmp/snow-rf10.exr" --png "$out/snow-rf10.png" --renormalize 10 --model fragment --quiet
"$pelt" render scenes/snow.toml -o "$tmp/snow-d10.exr" --png "$out/snow-d10.png" --density 10 --quiet
echo snow
