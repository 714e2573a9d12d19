#!/usr/bin/env bash
# Install Hubot on a robot CPU: deploy/install.sh ROLE [ADDRESS] [auth|plain]  (as root, from the source tree)
#   motion  - the motion CPU: hubot-motion (servos on can0, brought up by systemd-networkd)
#   sensing - the sensing CPU: hubot-sensing (camera device:0)
#   hil     - one machine, hardware-in-loop: vcan0 (systemd-networkd) + sim + motion + sensing
#   remote  - one machine without SocketCAN: hubot-canbus bridge + sim + motion + sensing
#   ADDRESS - the motion CPU's address the others connect to (needed for motion and sensing;
#             127.0.0.1 for hil and remote)
#   auth    - (default) Zenoh user/password, access control and TLS: the motion CPU makes the
#             credentials in /etc/hubot/zenoh (deploy/make-certs.sh); the sensing CPU needs
#             ca.pem and sensing.password copied there first. plain: none (a lab bench only).
set -euo pipefail
usage="usage: deploy/install.sh motion|sensing|hil|remote [ADDRESS] [auth|plain]"
role=${1:?$usage}
case "$role" in motion|sensing|hil|remote) ;; *) echo "unknown role $role; $usage" >&2; exit 2 ;; esac
case "$role" in hil|remote) address=${2:-127.0.0.1} ;; *) address=${2:?$role needs the address of the motion CPU; $usage} ;; esac
security=${3:-auth}
case "$security" in auth|plain) ;; *) echo "$security: $usage" >&2; exit 2 ;; esac
src=$(cd "$(dirname "$0")/.." && pwd)
zdir=/etc/hubot/zenoh
if [ "$security" = auth ] && [ "$role" = sensing ]; then
  for f in ca.pem sensing.password; do
    [ -f "$zdir/$f" ] || { echo "install: $zdir/$f is missing: copy it from the motion CPU (docs/deploy.md)" >&2
                           exit 2; }
  done
fi
id hubot >/dev/null 2>&1 || useradd --system --home /var/lib/hubot --shell /usr/sbin/nologin hubot
getent group video >/dev/null && usermod -a -G video hubot
install -d -m 0755 /opt/hubot /etc/hubot
[ "$src" = /opt/hubot/src ] || { rm -rf /opt/hubot/src; cp -r "$src" /opt/hubot/src; }
[ -x /opt/hubot/venv/bin/python ] || python3 -m venv /opt/hubot/venv
/opt/hubot/venv/bin/pip install -q /opt/hubot/src
if [ "$security" = auth ] && [ "$role" != sensing ]; then
  # The credentials (kept when they exist): a robot CA, the entry's certificate for ADDRESS, one password per user.
  HUBOT_SERVICE_USER=hubot bash "$src/deploy/make-certs.sh" "$zdir" "$address"
elif [ "$security" = auth ]; then
  chown hubot "$zdir/sensing.password" && chmod 0600 "$zdir/sensing.password"
fi
if [ ! -f /etc/hubot/hubot.toml ]; then
  bash "$src/deploy/robot-config.sh" "$role" "$address" "$security" > /etc/hubot/hubot.toml.new
  HUBOT_ZENOH__USER=$([ "$role" = sensing ] && echo sensing || echo motion) \
    /opt/hubot/venv/bin/hubot config check --config /etc/hubot/hubot.toml.new
  install -m 0640 -g hubot /etc/hubot/hubot.toml.new /etc/hubot/hubot.toml && rm -f /etc/hubot/hubot.toml.new
fi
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
