#!/usr/bin/env bash
# Debian libraries the Python wheels need at import time (open3d: libusb, GL, OpenMP).
# Installs only what is missing; needs root (or sudo) only when something is missing.
set -euo pipefail
need=()
for pkg in libusb-1.0-0 libgl1 libgomp1; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need+=("$pkg")
done
if [ ${#need[@]} -eq 0 ]; then exit 0; fi
if ! command -v apt-get >/dev/null; then
  echo "setup-system: missing ${need[*]} and no apt-get; install them by hand" >&2; exit 1
fi
sudo_cmd=""; [ "$(id -u)" -eq 0 ] || sudo_cmd="sudo"
$sudo_cmd apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq "${need[@]}"
