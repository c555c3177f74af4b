#!/usr/bin/env bash
# A bench certificate authority and one certificate per service, for mutual TLS between
# the rig's Zenoh router and its clients.  For a bench or a test only: on a rig use the
# operator's CA (docs/security.md says how).
#
#   deploy/bench-ca.sh OUT_DIR [ADDRESS ...]
#
# OUT_DIR gets ca.pem (the trust anchor every service loads), ca.key (keep it off the
# rig), and NAME.pem / NAME.key for router, controller, plant and hmi.  Each certificate's
# common name is its identity in the router's [access] roles; its subject alternative
# names are 127.0.0.1, localhost, the name itself and every ADDRESS given (the addresses
# the router listens on: clients check the router's certificate against them).
# OUT_DIR/opcua gets the OPC UA application certificates (RSA 2048, for Basic256Sha256):
# controller.pem / .key for the controller's server (URI urn:stickslip:controller:opcua)
# and hmi.pem / .key for the rig's HMI client (URI urn:stickslip:hmi), both signed by
# the same CA, and trusted/ca.pem: the folder hmi.opcua_trusted_clients names.
set -euo pipefail
out=${1:?usage: bench-ca.sh OUT_DIR [ADDRESS ...]}
shift
mkdir -p "$out"
umask 077
days=${BENCH_CA_DAYS:-30}
curve=(-newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes)
openssl req -x509 "${curve[@]}" -days "$days" -subj "/CN=stickslip bench CA" \
    -keyout "$out/ca.key" -out "$out/ca.pem" 2>/dev/null
for name in router controller plant hmi; do
    san="IP:127.0.0.1,DNS:localhost,DNS:$name"
    for address in "$@"; do san="$san,IP:$address"; done
    printf 'subjectAltName=%s\nextendedKeyUsage=serverAuth,clientAuth\n' "$san" > "$out/$name.ext"
    openssl req "${curve[@]}" -subj "/CN=$name" -keyout "$out/$name.key" -out "$out/$name.csr" 2>/dev/null
    openssl x509 -req -in "$out/$name.csr" -CA "$out/ca.pem" -CAkey "$out/ca.key" \
        -CAcreateserial -days "$days" -extfile "$out/$name.ext" -out "$out/$name.pem" 2>/dev/null
    rm -f "$out/$name.csr" "$out/$name.ext"
done
mkdir -p "$out/opcua/trusted"
for pair in controller:urn:stickslip:controller:opcua:serverAuth hmi:urn:stickslip:hmi:clientAuth; do
    name=${pair%%:*}
    rest=${pair#*:}
    uri=${rest%:*}
    usage=${rest##*:}
    ext="$out/opcua/$name.ext"
    printf 'subjectAltName=URI:%s,DNS:localhost,IP:127.0.0.1
' "$uri" > "$ext"
    printf 'keyUsage=critical,digitalSignature,nonRepudiation,keyEncipherment,dataEncipherment
' >> "$ext"
    printf 'extendedKeyUsage=%s
basicConstraints=critical,CA:FALSE
' "$usage" >> "$ext"
    openssl req -newkey rsa:2048 -nodes -subj "/CN=stickslip $name" \
        -keyout "$out/opcua/$name.key" -out "$out/opcua/$name.csr" 2>/dev/null
    openssl x509 -req -in "$out/opcua/$name.csr" -CA "$out/ca.pem" -CAkey "$out/ca.key" \
        -CAcreateserial -days "$days" -extfile "$ext" -out "$out/opcua/$name.pem" 2>/dev/null
    rm -f "$out/opcua/$name.csr" "$ext"
done
cp "$out/ca.pem" "$out/opcua/trusted/ca.pem"
rm -f "$out/ca.srl"
chmod 0644 "$out"/*.pem "$out"/opcua/*.pem "$out"/opcua/trusted/*.pem
echo "bench CA and certificates for router, controller, plant, hmi in $out (OPC UA: $out/opcua)"
