#!/usr/bin/env bash
# Renders the gallery: each real model without renormalization and with
# RenormalizationFactor 6, into docs/gallery/*.png. Needs ../shared beside
# the checkout and a release build (cargo build --release).
set -euo pipefail
cd "$(dirname "$0")/../.."
pelt=target/release/pelt
out=docs/gallery
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for scene in scenes/gallery/*.toml; do
  name=$(basename "$scene" .toml)
  "$pelt" render "$scene" -o "$tmp/$name.exr" --png "$out/$name.png" --quiet
  "$pelt" renormalize "$tmp/$name.exr" --factor 6 -o "$tmp/$name-rf6.exr" --png "$out/$name-rf6.png" --quiet
  echo "$name"
done
