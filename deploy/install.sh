#!/usr/bin/env bash
# Install Hubot on a robot CPU: deploy/install.sh motion|sensing|hil  (run as root from the source tree)
#   motion  - the motion CPU: hubot-motion (servos on can0, brought up by systemd-networkd)
#   sensing - the sensing CPU: hubot-sensing (camera device:0)
#   hil     - one machine, hardware-in-loop: vcan0 (systemd-networkd) + sim + motion + sensing
#   remote  - one machine without SocketCAN: hubot-canbus bridge + sim + motion + sensing
set -euo pipefail
role=${1:?usage: deploy/install.sh motion|sensing|hil|remote}
case "$role" in motion|sensing|hil|remote) ;; *) echo "unknown role $role" >&2; exit 2 ;; esac
src=$(cd "$(dirname "$0")/.." && pwd)
id hubot >/dev/null 2>&1 || useradd --system --home /var/lib/hubot --shell /usr/sbin/nologin hubot
getent group video >/dev/null && usermod -a -G video hubot
install -d -m 0755 /opt/hubot /etc/hubot
[ "$src" = /opt/hubot/src ] || { rm -rf /opt/hubot/src; cp -r "$src" /opt/hubot/src; }
[ -x /opt/hubot/venv/bin/python ] || python3 -m venv /opt/hubot/venv
/opt/hubot/venv/bin/pip install -q /opt/hubot/src
[ -f /etc/hubot/hubot.toml ] || install -m 0640 -g hubot "$src/deploy/hubot.robot.toml" /etc/hubot/hubot.toml
install -m 0644 "$src"/deploy/systemd/*.service "$src"/deploy/systemd/hubot.target /etc/systemd/system/

# The servo bus at boot: networkd creates vcan0 (hil) or configures can0 (motion).
bus_dropin() {  # make motion and sim depend on the bus device: no bus, no servo process
  for unit in "$@"; do
    install -d "/etc/systemd/system/$unit.d"
    printf '[Unit]\nBindsTo=%s\nAfter=%s\n' "$BUS_UNIT" "$BUS_UNIT" > "/etc/systemd/system/$unit.d/bus.conf"
  done
}
case "$role" in
  motion) install -m 0644 "$src/deploy/networkd/80-hubot-can0.network" /etc/systemd/network/
          BUS_UNIT=sys-subsystem-net-devices-can0.device bus_dropin hubot-motion.service ;;
  hil)    modprobe vcan 2>/dev/null || echo "warning: no vcan kernel module; use the remote role" >&2
          install -m 0644 "$src"/deploy/networkd/80-hubot-vcan0.* /etc/systemd/network/
          BUS_UNIT=sys-subsystem-net-devices-vcan0.device bus_dropin hubot-motion.service hubot-sim.service ;;
  remote) BUS_UNIT=hubot-canbus.service bus_dropin hubot-motion.service hubot-sim.service ;;
esac
if [ "$role" = motion ] || [ "$role" = hil ]; then
  systemctl enable systemd-networkd.service
  systemctl restart systemd-networkd.service
fi
systemctl daemon-reload
case "$role" in
  motion)  units="hubot-motion.service" ;;
  sensing) units="hubot-sensing.service" ;;
  hil)     units="hubot-motion.service hubot-sim.service hubot-sensing.service" ;;
  remote)  units="hubot-canbus.service hubot-motion.service hubot-sim.service hubot-sensing.service" ;;
esac
# shellcheck disable=SC2086
systemctl enable $units hubot.target
systemctl start hubot.target
systemctl --no-pager status hubot.target $units | head -60
