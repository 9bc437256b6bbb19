#!/usr/bin/env bash
# Makes a lab's certificates and zenoh configurations for TLS between hosts with access
# control (data/zenoh/): a CA, one key and certificate per node whose common name is its
# identity in the router's access-control list, and a config per node from the templates.
#
# Usage: scripts/make-lab-certs.sh OUT_DIR [--router HOST:PORT] [--host NAME_OR_IP]... [NODE...]
#   --router  where the router listens (default 127.0.0.1:7447); its host goes into the
#             router's certificate, which the nodes check it by
#   --host    another name or address a node's certificate answers to (repeat)
#   NODE      the identities (default: router twin controller human-tracker operator recorder viz)
# Then, on each machine, with the files of its node (and ca.pem):
#   twin router --zenoh-config OUT_DIR/router.json5
#   twin sim --zenoh-config OUT_DIR/twin.json5     (and so on; or, all on one host:)
#   twin run --split --zenoh-config-dir OUT_DIR
# Keys are written readable by their owner only; ca.key signs new nodes: keep it off the lab's
# machines once they have their certificates.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
[ $# -ge 1 ] || { sed -n 2,17p "$0" >&2; exit 2; }
out=$1
shift
router=127.0.0.1:7447
hosts=(localhost 127.0.0.1)
nodes=()
while [ $# -gt 0 ]; do
  case "$1" in
    --router) router=$2; shift 2 ;;
    --host) hosts+=("$2"); shift 2 ;;
    -*) echo "unknown option $1" >&2; exit 2 ;;
    *) nodes+=("$1"); shift ;;
  esac
done
[ ${#nodes[@]} -gt 0 ] || nodes=(router twin controller human-tracker operator recorder viz)
router_host=${router%:*}
hosts+=("$router_host")
command -v openssl >/dev/null || { echo "openssl is needed (apt-get install openssl)" >&2; exit 1; }
mkdir -p "$out"
out="$(cd "$out" && pwd)"
umask 077
san=""
for h in $(printf '%s\n' "${hosts[@]}" | sort -u); do
  if [[ "$h" =~ ^[0-9.]+$ || "$h" == *:* ]]; then san+="IP:$h,"; else san+="DNS:$h,"; fi
done
san=${san%,}
if [ ! -f "$out/ca.pem" ]; then
  openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$out/ca.key" 2>/dev/null
  openssl req -x509 -new -key "$out/ca.key" -sha256 -days 3650 -subj "/CN=panda-twin lab CA" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
    -addext "subjectKeyIdentifier=hash" -out "$out/ca.pem" 2>/dev/null
fi
for n in "${nodes[@]}"; do
  openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$out/$n.key" 2>/dev/null
  openssl req -new -key "$out/$n.key" -subj "/CN=$n" -out "$out/$n.csr" 2>/dev/null
  printf '%s\n' "basicConstraints=critical,CA:FALSE" "keyUsage=critical,digitalSignature" \
    "extendedKeyUsage=serverAuth,clientAuth" "subjectAltName=$san" \
    "subjectKeyIdentifier=hash" "authorityKeyIdentifier=keyid" > "$out/$n.ext"
  openssl x509 -req -in "$out/$n.csr" -CA "$out/ca.pem" -CAkey "$out/ca.key" -CAcreateserial \
    -days 825 -sha256 -extfile "$out/$n.ext" -out "$out/$n.pem" 2>/dev/null
  rm -f "$out/$n.csr" "$out/$n.ext"
  template=node
  [ "$n" = router ] && template=router
  sed -e '/^\/\/@/d' -e "s|@PKI@|$out|g" -e "s|@NAME@|$n|g" -e "s|@ROUTER@|tls/$router|g" \
    -e "s|@LISTEN@|tls/$router|g" "$here/data/zenoh/$template.json5" > "$out/$n.json5"
  chmod 644 "$out/$n.pem" "$out/$n.json5"
done
chmod 644 "$out/ca.pem"
echo "lab certificates and configs in $out: ${nodes[*]} (router at tls/$router; names $san)"
