#!/usr/bin/env bash
# The one Debian package the Python stack needs: open3d links against libusb-1.0.
set -euo pipefail
export PATH="$PATH:/sbin:/usr/sbin"  # ldconfig lives here; a normal user's PATH may lack it
# grep reads all of ldconfig's output: with grep -q and pipefail, ldconfig's SIGPIPE would fail the check
if ldconfig -p 2>/dev/null | grep 'libusb-1.0.so.0' >/dev/null; then
  exit 0
fi
if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
  echo "installing libusb-1.0-0 (needed by open3d)"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q libusb-1.0-0 >/dev/null 2>&1 || {
    apt-get update -q >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -q libusb-1.0-0 >/dev/null; }
else
  echo "open3d needs libusb-1.0. Run: sudo apt-get install -y libusb-1.0-0" >&2
  exit 1
fi
