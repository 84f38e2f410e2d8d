#!/usr/bin/env bash
# Refresh the web app's third-party assets from npm (pinned versions; see the README there).
set -euo pipefail
dest="$(cd "$(dirname "$0")/.." && pwd)/src/plugwork/service/static/vendor"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
cd "$work"
npm pack --silent three@0.170.0 urdf-loader@0.13.1 uplot@1.6.31 >/dev/null
for p in three urdf-loader uplot; do mkdir "$p"; tar xzf "$p"-*.tgz -C "$p" --strip-components 1; done
mkdir -p "$dest"/three/examples/jsm/{controls,loaders} "$dest"/urdf-loader "$dest"/uplot
cp three/build/three.module.min.js three/LICENSE "$dest"/three/
for f in controls/OrbitControls.js controls/TransformControls.js loaders/STLLoader.js loaders/ColladaLoader.js loaders/TGALoader.js; do
  cp "three/examples/jsm/$f" "$dest/three/examples/jsm/$f"
done
cp urdf-loader/src/URDFLoader.js urdf-loader/src/URDFClasses.js "$dest"/urdf-loader/
cp uplot/dist/uPlot.iife.min.js uplot/dist/uPlot.min.css uplot/LICENSE "$dest"/uplot/
echo "vendored into $dest"
