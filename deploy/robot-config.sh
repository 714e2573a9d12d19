#!/usr/bin/env bash
# Print /etc/hubot/hubot.toml for one CPU: deploy/robot-config.sh ROLE ADDRESS [auth|plain]
#   ROLE     motion | sensing | hil | remote (as deploy/install.sh)
#   ADDRESS  the motion CPU's address the others connect to (127.0.0.1 on a one-machine robot)
#   auth     (default) user/password, access control and TLS with the credentials of
#            deploy/make-certs.sh in /etc/hubot/zenoh (deploy/zenoh/hubot.auth.toml, docs/security.md)
#   plain    no authentication: plain TCP, for a lab bench only
# Built from deploy/hubot.robot.toml; the role sets the bus (can0, vcan0 or the bridge) and the camera.
set -euo pipefail
usage="usage: deploy/robot-config.sh motion|sensing|hil|remote ADDRESS [auth|plain]"
role=${1:?$usage}
address=${2:?$usage}
security=${3:-auth}
here=$(cd "$(dirname "$0")" && pwd)
case "$role" in motion|sensing|hil|remote) ;; *) echo "robot-config: unknown role $role; $usage" >&2; exit 2 ;; esac
case "$security" in auth) scheme=tls ;; plain) scheme=tcp ;; *) echo "robot-config: $security: $usage" >&2; exit 2 ;; esac
[[ "$address" =~ ^[A-Za-z0-9.:-]+$ ]] || { echo "robot-config: $address is not an address or host name" >&2; exit 2; }
# Every spelling of "all interfaces" made of zeros, dots and colons (hubot config check refuses the rest).
if [[ "$address" =~ ^[0.:]+$ ]]; then echo "robot-config: $address is a wildcard; name the motion CPU's address" >&2; exit 2; fi
[[ "$address" == *:* ]] && host="[$address]" || host=$address

echo "# Written by deploy/robot-config.sh $role $address $security on $(date -u +%Y-%m-%d)."
# The template with this role's entry, bus and (auth) the credentials' keys after the entry.
awk -v entry="$scheme/$host:7447" -v role="$role" -v security="$security" -v auth="$here/zenoh/hubot.auth.toml" '
  NR <= 2 { next }                                   # the template header
  /^entry = / {
    print "entry = \"" entry "\""
    if (security == "auth") {
      zen = 0
      while ((getline line < auth) > 0) {
        if (line ~ /^\[/) { zen = (line == "[zenoh]"); continue }
        if (!zen || line ~ /^entry = / || line ~ /^# The motion CPU/) continue
        # The sensing CPU only connects: the files of the listening side are not there.
        if (role == "sensing" && line ~ /^(users_file|acl_file|tls_cert_file|tls_key_file) = |^# Read by hubot-motion/) continue
        print line
      }
    }
    next
  }
  /^interface = "socketcan"/ && role == "remote" { print "interface = \"remote\""; next }
  /^channel = "vcan0"/ && role == "remote" { print "channel = \"ws://127.0.0.1:54701/\""; next }
  /^channel = "vcan0"/ && role == "motion" { print "channel = \"can0\""; next }
  { print }
' "$here/hubot.robot.toml"
if [ "$role" = sensing ]; then
  printf '\n[sensing]\n# The sensing CPU'"'"'s camera: the head camera, its view moved by the head'"'"'s servos.\ncamera = "device:0"\ncamera_motion = "head"\n'
fi
