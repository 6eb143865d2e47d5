#!/usr/bin/env bash
# Refreshes host/assets/viewer/model-viewer-umd.min.js from the npm registry
# (Google's <model-viewer> web component with three.js bundled, the UMD
# build: a classic script, so an eval report's index.html shows its GLBs
# from file:// with no server). The binary embeds it and eval copies it
# into each report.
set -euo pipefail
cd "$(dirname "$0")/../.."
version=${1:-4.4.0}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
(cd "$tmp" && npm pack --silent "@google/model-viewer@$version" >/dev/null && tar xzf google-model-viewer-*.tgz)
cp "$tmp/package/dist/model-viewer-umd.min.js" host/assets/viewer/
cp "$tmp/package/LICENSE" host/assets/viewer/LICENSE-model-viewer
echo "host/assets/viewer: @google/model-viewer $version"
