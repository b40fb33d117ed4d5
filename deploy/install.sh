#!/usr/bin/env sh
# Installs the slamnav runtime on the robot's computer (run as root on the robot):
#   sudo deploy/install.sh path/to/slamnav-runtime configs/turtlebot.toml configs/policies/ours-24.policy
set -eu
BIN=${1:?usage: install.sh BINARY CONFIG POLICY}
CONFIG=${2:?usage: install.sh BINARY CONFIG POLICY}
POLICY=${3:?usage: install.sh BINARY CONFIG POLICY}
HERE=$(dirname "$0")

id slamnav >/dev/null 2>&1 || useradd --system --home-dir /var/lib/slamnav --shell /usr/sbin/nologin slamnav
install -d -o root -g root -m 0755 /opt/slamnav/bin /etc/slamnav /etc/slamnav/policies
install -d -o slamnav -g slamnav -m 0755 /var/lib/slamnav
install -o root -g root -m 0755 "$BIN" /opt/slamnav/bin/slamnav-runtime
install -o root -g root -m 0644 "$CONFIG" /etc/slamnav/turtlebot.toml
install -o root -g root -m 0644 "$POLICY" /etc/slamnav/policies/
install -o root -g root -m 0644 "$HERE/can/slamnav_drive.dbc" /etc/slamnav/
# The config names its policy relative to itself (policies/<name>.policy).
/opt/slamnav/bin/slamnav-runtime --config /etc/slamnav/turtlebot.toml --check-config >/dev/null
install -o root -g root -m 0644 "$HERE/systemd/slamnav-runtime.service" /etc/systemd/system/
systemctl daemon-reload
systemctl enable slamnav-runtime.service
echo "installed; start with: systemctl start slamnav-runtime"
