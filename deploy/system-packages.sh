#!/usr/bin/env bash
# The system tools the test suite needs beside .venv, installed from Debian's packages
# when missing (as root; otherwise it says what to install): systemd-analyze (unit
# checks), openssl (bench certificates), ip (network namespaces), mount, and Debian's
# chromium with its chromedriver (the web HMI's browser tests; nothing is downloaded at
# test time).
set -euo pipefail
missing=()
command -v systemd-analyze >/dev/null 2>&1 || missing+=(systemd)
command -v openssl >/dev/null 2>&1 || missing+=(openssl)
command -v ip >/dev/null 2>&1 || missing+=(iproute2)
command -v mount >/dev/null 2>&1 || missing+=(mount)
[ -x /usr/bin/chromium ] || missing+=(chromium)
[ -x /usr/bin/chromedriver ] || missing+=(chromium-driver)
if [ ${#missing[@]} -eq 0 ]; then
    exit 0
fi
if [ "$(id -u)" -ne 0 ]; then
    echo "system-packages: missing ${missing[*]}; install them (apt-get install ${missing[*]})" >&2
    exit 0
fi
echo "system-packages: installing ${missing[*]}" >&2
apt-get update -qq
DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
