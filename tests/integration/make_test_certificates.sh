#!/usr/bin/env bash
# Certificates for the TLS tests, made fresh by `openssl` in folder $1: a CA (ca.crt) and, signed
# by it, server (127.0.0.1 and localhost), renewed (the same names, another serial: SIGHUP),
# elsewhere (only DNS:elsewhere.example: the wrong host) and expired (valid in 2020 only); and
# selfsigned, which no CA vouches for. P-256 keys: quick to make.
#
#   make_test_certificates.sh DIR [NODE...]
#
# Each NODE named after DIR gets NODE.crt and NODE.key, signed by the same CA for 127.0.0.1 and
# localhost, good for both ends of a connection (serverAuth and clientAuth): the NATS nodes'
# certificates, which they present both as servers and when they open routes to each other
# (scripts/cluster.sh, tests/integration/cluster_test.cpp).
set -euo pipefail
cd "$1"
shift
key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1.key" 2>/dev/null; }
csr() { openssl req -new -key "$1.key" -subj "/CN=$1" -out "$1.csr"; }
key ca
openssl req -x509 -new -key ca.key -subj "/CN=handcast test CA" -days 2 -out ca.crt \
  -addext basicConstraints=critical,CA:TRUE -addext keyUsage=critical,keyCertSign,cRLSign
signed() {  # NAME SAN [EXTENDED_KEY_USAGE]
  key "$1"
  csr "$1"
  printf 'subjectAltName=%s\nextendedKeyUsage=%s\n' "$2" "${3:-serverAuth}" >"$1.ext"
  openssl x509 -req -in "$1.csr" -CA ca.crt -CAkey ca.key -CAcreateserial -days 2 \
    -extfile "$1.ext" -out "$1.crt" 2>/dev/null
}
signed server "IP:127.0.0.1,DNS:localhost"
signed renewed "IP:127.0.0.1,DNS:localhost"
signed elsewhere "DNS:elsewhere.example"
for node in "$@"; do signed "$node" "IP:127.0.0.1,DNS:localhost" serverAuth,clientAuth; done
key selfsigned
openssl req -x509 -new -key selfsigned.key -subj "/CN=selfsigned" -days 2 -out selfsigned.crt \
  -addext subjectAltName=IP:127.0.0.1
# `openssl x509` cannot date a certificate in the past; `openssl ca` can.
mkdir -p ca-db
: >ca-db/index.txt
echo 1000 >ca-db/serial
cat >ca.cnf <<'CNF'
[ca]
default_ca = test
[test]
database = ca-db/index.txt
serial = ca-db/serial
new_certs_dir = ca-db
default_md = sha256
policy = any
copy_extensions = copy
[any]
commonName = supplied
CNF
key expired
openssl req -new -key expired.key -subj "/CN=expired" -addext subjectAltName=IP:127.0.0.1 \
  -out expired.csr
openssl ca -batch -config ca.cnf -cert ca.crt -keyfile ca.key -in expired.csr -out expired.crt \
  -startdate 20200101000000Z -enddate 20200102000000Z 2>/dev/null
