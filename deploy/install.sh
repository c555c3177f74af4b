#!/usr/bin/env bash
# Install the stickslip services on a rig host or HIL bench.  Run as root from a checkout:
#   sudo PREFIX=/opt/stickslip deploy/install.sh
# It copies the checkout to $PREFIX, builds $PREFIX/.venv, creates the unprivileged user
# `stickslip`, renders the units into /etc/systemd/system and installs the example configs
# into /etc/stickslip (existing configs are kept).  It enables nothing: see the README.
set -euo pipefail

PREFIX=${PREFIX:-/opt/stickslip}
SRC=$(cd "$(dirname "$0")/.." && pwd)
UNIT_DIR=${UNIT_DIR:-/etc/systemd/system}
CONF_DIR=${CONF_DIR:-/etc/stickslip}

if ! id stickslip >/dev/null 2>&1; then
    useradd --system --home-dir /var/lib/stickslip --shell /usr/sbin/nologin stickslip
fi
mkdir -p "$PREFIX"
if [ "$SRC" != "$PREFIX" ]; then
    tar -C "$SRC" --exclude=.venv --exclude=runs --exclude=.git -cf - . | tar -C "$PREFIX" -xf -
fi
make -C "$PREFIX" .venv/.installed-stamp
install -d -m 0755 "$CONF_DIR"
for cfg in controller.toml plant.toml; do
    [ -e "$CONF_DIR/$cfg" ] || install -m 0644 "$PREFIX/deploy/config/$cfg" "$CONF_DIR/$cfg"
done
# the configs' JSON Schemas (an editor validates the TOML files against them), kept current
install -d -m 0755 "$CONF_DIR/schema"
install -m 0644 "$PREFIX"/deploy/config/schema/*.schema.json "$CONF_DIR/schema/"
# a rig's router config; its certificates go to $CONF_DIR/pki (docs/security.md)
[ -e "$CONF_DIR/router.toml" ] || install -m 0644 "$PREFIX/deploy/config/router-rig.toml" "$CONF_DIR/router.toml"
install -d -m 0750 -g stickslip "$CONF_DIR/pki"
# the rig controller's command-signing key (controller-rig.toml, plant-rig.toml); a gateway
# on another host gets a copy of it by the operator's own secure means (docs/security.md)
install -d -m 0750 -g stickslip "$CONF_DIR/keys"
if [ ! -e "$CONF_DIR/keys/writer-1.key" ]; then
    "$PREFIX/.venv/bin/stickslip" writer-key "$CONF_DIR/keys/writer-1.key"
    chown stickslip:stickslip "$CONF_DIR/keys/writer-1.key"
fi
# the well the rig config derives tau from: the paper's table until the operator's own
[ -e "$CONF_DIR/well.toml" ] || install -m 0644 "$PREFIX/rigkit/default_well.toml" "$CONF_DIR/well.toml"
for unit in "$PREFIX"/deploy/systemd/stickslip*.*; do
    sed "s|@PREFIX@|$PREFIX|g" "$unit" > "$UNIT_DIR/$(basename "$unit")"
    chmod 0644 "$UNIT_DIR/$(basename "$unit")"
done
systemd-analyze verify --recursive-errors=no "$UNIT_DIR"/stickslip*
if [ -d /run/systemd/system ]; then
    systemctl daemon-reload
fi
echo "installed under $PREFIX; HIL bench: systemctl enable --now stickslip.target;"
echo "rig: certificates into $CONF_DIR/pki, the drop-ins of deploy/systemd/rig/ into"
echo "$UNIT_DIR, then systemctl enable --now stickslip-router.service stickslip-controller.service"
