#!/usr/bin/env bash
# Install Hubot on a robot CPU: deploy/install.sh motion|sensing|hil  (run as root from the source tree)
#   motion  - the motion CPU: hubot-motion (servos on can0, see /etc/hubot/hubot.toml)
#   sensing - the sensing CPU: hubot-sensing (camera device:0)
#   hil     - one machine, hardware-in-loop: vcan0 + sim + motion + sensing
set -euo pipefail
role=${1:?usage: deploy/install.sh motion|sensing|hil}
src=$(cd "$(dirname "$0")/.." && pwd)
id hubot >/dev/null 2>&1 || useradd --system --home /var/lib/hubot --create-home hubot
mkdir -p /opt/hubot /etc/hubot
[ "$src" = /opt/hubot/src ] || { rm -rf /opt/hubot/src; cp -r "$src" /opt/hubot/src; }
[ -x /opt/hubot/venv/bin/python ] || python3 -m venv /opt/hubot/venv
/opt/hubot/venv/bin/pip install -q /opt/hubot/src
[ -f /etc/hubot/hubot.toml ] || cp "$src/deploy/hubot.robot.toml" /etc/hubot/hubot.toml
install -m 0644 "$src"/deploy/systemd/*.service /etc/systemd/system/
systemctl daemon-reload
case "$role" in
  motion)  systemctl enable --now hubot-motion.service ;;
  sensing) systemctl enable --now hubot-sensing.service ;;
  hil)     systemctl enable --now hubot-vcan.service hubot-motion.service hubot-sim.service hubot-sensing.service ;;
  *) echo "unknown role $role" >&2; exit 2 ;;
esac
systemctl --no-pager status "hubot-*" | head -40
