#!/usr/bin/env bash
# Make the robot's Zenoh credentials: deploy/make-certs.sh DIR ADDRESS [ADDRESS...]   (docs/security.md)
#   DIR      where to write them (on the robot: /etc/hubot/zenoh); existing files are kept, so a re-run
#            only fills in what is missing and never changes a password or key in use
#   ADDRESS  the motion CPU's addresses or names the others connect to (the entry's certificate names them)
# Writes: ca.pem + ca.key (a robot CA), motion.pem + motion.key (the entry's TLS certificate),
#   <user>.password for motion sensing sim operator viewer, users.txt (the dictionary hubot-motion checks),
#   operator.json5 / viewer.json5 (zenoh-cli --config files). Secrets are mode 0600.
#   HUBOT_SERVICE_USER=hubot  also hands the service's files (motion.key, users.txt, the three process
#   passwords) to that user; give operator.* and viewer.* to the people who use them.
set -euo pipefail
dir=${1:?usage: deploy/make-certs.sh DIR ADDRESS [ADDRESS...]}
shift
[ "$#" -ge 1 ] || { echo "usage: deploy/make-certs.sh DIR ADDRESS [ADDRESS...]" >&2; exit 2; }
command -v openssl >/dev/null || { echo "make-certs: openssl is not installed (apt-get install openssl)" >&2; exit 2; }
USERS="motion sensing sim operator viewer"
umask 077
mkdir -p "$dir"
chmod 0755 "$dir"

san=""
for a in "$@"; do
  if [[ "$a" =~ ^[0-9.]+$ || "$a" == *:* ]]; then san+="IP:$a,"; else san+="DNS:$a,"; fi
done
san=${san%,}

if [ ! -f "$dir/ca.pem" ]; then
  openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -days 3650 \
    -keyout "$dir/ca.key" -out "$dir/ca.pem" -subj "/CN=hubot robot CA" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" 2>/dev/null
  chmod 0644 "$dir/ca.pem"
fi
if [ ! -f "$dir/motion.pem" ]; then
  ext=$(mktemp)
  trap 'rm -f "$ext" "$dir/motion.csr"' EXIT
  printf 'subjectAltName=%s\nbasicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=serverAuth\n' \
    "$san" >"$ext"
  openssl req -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -keyout "$dir/motion.key" \
    -out "$dir/motion.csr" -subj "/CN=hubot-motion" 2>/dev/null
  openssl x509 -req -in "$dir/motion.csr" -CA "$dir/ca.pem" -CAkey "$dir/ca.key" -set_serial "0x$(openssl rand -hex 16)" \
    -days 825 -out "$dir/motion.pem" -extfile "$ext" 2>/dev/null
  chmod 0644 "$dir/motion.pem"
  echo "make-certs: entry certificate for $san"
fi

for u in $USERS; do
  [ -f "$dir/$u.password" ] || openssl rand -hex 24 >"$dir/$u.password"
done
tmp=$(mktemp "$dir/.users.XXXXXX")
for u in $USERS; do printf '%s:%s\n' "$u" "$(head -n1 "$dir/$u.password")"; done >"$tmp"
mv "$tmp" "$dir/users.txt"

for u in operator viewer; do
  [ -f "$dir/$u.json5" ] && continue
  cat >"$dir/$u.json5" <<EOF
// zenoh-cli as the $u: zenoh --mode client --config $dir/$u.json5 --connect tls/ADDRESS:7447 ...
{
  mode: "client",
  scouting: { multicast: { enabled: false } },
  transport: {
    auth: { usrpwd: { user: "$u", password: "$(head -n1 "$dir/$u.password")" } },
    link: { tls: { root_ca_certificate: "$dir/ca.pem" } },
  },
}
EOF
done
chmod 0600 "$dir"/*.password "$dir"/*.json5 "$dir/users.txt" "$dir/ca.key" "$dir/motion.key"

if [ -n "${HUBOT_SERVICE_USER:-}" ]; then
  for f in motion.key users.txt motion.password sensing.password sim.password; do
    chown "$HUBOT_SERVICE_USER" "$dir/$f"
  done
fi
echo "make-certs: credentials in $dir"
