#!/usr/bin/env bash
# Makes the robot's CA and the certificates its zenoh peers present (mutual TLS):
#   deploy/tls/make-certs.sh OUT_DIR ROBOT_HOSTNAME [CLIENT_NAME ...]
# OUT_DIR/ca.pem is the CA both sides trust; OUT_DIR/robot.{pem,key} is the listening side (the
# zenoh router or bridge on the robot, named ROBOT_HOSTNAME); each CLIENT_NAME gets
# OUT_DIR/CLIENT_NAME.{pem,key} with CLIENT_NAME as its common name (default: slamnav-runtime,
# the name deploy/zenoh/zenoh-bridge-ros2dds-tls.json5 lets publish). Keep ca.key offline:
# whoever holds it can mint a certificate that drives the robot.
set -euo pipefail
out="${1:?OUT_DIR}"; host="${2:?ROBOT_HOSTNAME}"; shift 2
clients=("${@:-slamnav-runtime}")
mkdir -p "$out" && cd "$out"
ec=(-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes)
openssl req -x509 "${ec[@]}" -keyout ca.key -out ca.pem -days 3650 -subj "/CN=slamnav robot CA" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign"
sign() {  # name, subject alternative names
    openssl req "${ec[@]}" -keyout "$1.key" -out "$1.csr" -subj "/CN=$1"
    printf 'subjectAltName=%s\nbasicConstraints=CA:FALSE\n' "$2" > "$1.ext"
    openssl x509 -req -in "$1.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -out "$1.pem" -days 825 -extfile "$1.ext"
    rm -f "$1.csr" "$1.ext"
}
sign robot "DNS:$host,DNS:localhost,IP:127.0.0.1"
for c in "${clients[@]}"; do sign "$c" "DNS:$c"; done
chmod 600 ./*.key
echo "CA and certificates in $out: install robot.* and ca.pem on the robot, <client>.* and ca.pem on each client"
