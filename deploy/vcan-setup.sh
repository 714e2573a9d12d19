#!/usr/bin/env bash
# Create a SocketCAN virtual bus for hardware-in-loop tests: deploy/vcan-setup.sh [vcan0]
set -euo pipefail
dev=${1:-vcan0}
if ip link show "$dev" >/dev/null 2>&1; then
  echo "$dev exists"; ip link set up "$dev"; exit 0
fi
if ! modprobe vcan 2>/dev/null && ! grep -qw vcan /proc/modules; then
  echo "error: this kernel has no vcan module; use can.interface=remote with hubot-canbus instead" >&2
  exit 1
fi
ip link add dev "$dev" type vcan
ip link set up "$dev"
echo "$dev up"
