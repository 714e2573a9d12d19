#!/usr/bin/env bash
# Create a SocketCAN virtual bus by hand: deploy/vcan-setup.sh [vcan0]
# At boot, systemd-networkd does this from deploy/networkd/80-hubot-vcan0.netdev (deploy/install.sh hil).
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
