#!/usr/bin/env bash
# Makes an SROS2 keystore for the thrust allocator with openssl alone (no sros2 needed):
#
#   scripts/make_keystore.sh KEYSTORE [--namespace NS] [--node NAME] [--domains MIN-MAX]
#                            [--data-protection NONE|SIGN|ENCRYPT]
#
# The layout is sros2's (`ros2 security create_keystore` / `create_enclave`):
#
#   KEYSTORE/public/{ca,identity_ca,permissions_ca}.cert.pem   (one CA: identity_ca and
#   KEYSTORE/private/{ca,identity_ca,permissions_ca}.key.pem    permissions_ca link to ca)
#   KEYSTORE/enclaves/governance.{xml,p7s}
#   KEYSTORE/enclaves/<enclave>/{cert.pem, key.pem, governance.p7s, permissions.{xml,p7s},
#                                identity_ca.cert.pem, permissions_ca.cert.pem}
#
# Keys are EC prime256v1, certificates and signatures SHA-256, the .p7s files S/MIME
# (multipart/signed, detached, text) signed by the permissions CA, as sros2 makes them. The
# governance is sros2's default (unauthenticated participants refused, join access control,
# discovery, liveliness and submessages encrypted, RTPS messages signed) with one change:
# data_protection_kind is NONE by default, not ENCRYPT. With RustDDS 0.15.1 a payload
# protected with SIGN or ENCRYPT never decodes at a peer in another process ("ring ...
# Unspecified" for every DATA; see README, Security); the payload is still encrypted on the
# wire, inside the submessage that metadata_protection_kind ENCRYPT protects.
# --data-protection ENCRYPT restores sros2's value. Domains: the ids MIN..MAX
# (default 0-232, every ROS domain, so that the tests' per-run domain ids need no new
# keystore). Each enclave's permissions name the node's topics and services (ROS names as
# DDS sees them: rt/<topic>, rq/<service>Request, rr/<service>Reply), one grant per enclave,
# subject CN=<enclave>, default DENY:
#
#   /<ns>/<node>  the node: subscribes wrench, robot_description, battery_state, /clock and
#                 its parameter requests; publishes thrust_command, allocation_status,
#                 achieved_wrench,
#                 /diagnostics, thrusters/*/cmd_thrust, its parameter replies,
#                 /parameter_events and /rosout
#   /topside      the pilot's station: publishes wrench; subscribes every output; calls all
#                 parameter services
#   /observer     a monitor: subscribes every output and calls the read-only parameter
#                 services (get, get types, list, describe); may NOT publish wrench
#
# Every enclave may also publish and subscribe ros_discovery_info, /parameter_events and
# /rosout, which every ros2-client (and rcl) node creates.
#
# Run the node in it:  ROS_SECURITY_ENABLE=true ROS_SECURITY_STRATEGY=Enforce \
#   ROS_SECURITY_KEYSTORE=KEYSTORE target/release/thrust_allocator --ros-args \
#   --enclave /thrust_allocator --params-file params/bluerov2_heavy.yaml
# (a node built with --features security).
set -euo pipefail
set -f   # topic patterns such as rt/thrusters/*/cmd_thrust are words, never file globs

usage() { echo "usage: make_keystore.sh KEYSTORE [--namespace NS] [--node NAME] [--domains MIN-MAX] [--data-protection NONE|SIGN|ENCRYPT]" >&2; exit 2; }
[ $# -ge 1 ] || usage
KS=$1; shift
NS=/ NODE=thrust_allocator DOMAINS=0-232 DATA_PROTECTION=NONE
while [ $# -gt 0 ]; do
  case $1 in
    --namespace) [ $# -ge 2 ] || usage; NS=$2; shift 2 ;;
    --node) [ $# -ge 2 ] || usage; NODE=$2; shift 2 ;;
    --domains) [ $# -ge 2 ] || usage; DOMAINS=$2; shift 2 ;;
    --data-protection) [ $# -ge 2 ] || usage; DATA_PROTECTION=$2; shift 2 ;;
    *) echo "error: make_keystore.sh: unknown argument '$1'" >&2; usage ;;
  esac
done
[[ $NS == /* ]] || NS=/$NS
NS=${NS%/}                       # "" for the root namespace, else "/ns" (no trailing /)
[[ $NODE =~ ^[A-Za-z][A-Za-z0-9_]*$ ]] || { echo "error: make_keystore.sh: --node '$NODE' is not a ROS node name" >&2; exit 2; }
[[ $DOMAINS =~ ^([0-9]+)-([0-9]+)$ ]] || { echo "error: make_keystore.sh: --domains '$DOMAINS' must be MIN-MAX" >&2; exit 2; }
DMIN=${BASH_REMATCH[1]} DMAX=${BASH_REMATCH[2]}
(( DMIN <= DMAX && DMAX <= 232 )) || { echo "error: make_keystore.sh: --domains '$DOMAINS' must have MIN <= MAX <= 232" >&2; exit 2; }
[[ $DATA_PROTECTION =~ ^(NONE|SIGN|ENCRYPT)$ ]] || { echo "error: make_keystore.sh: --data-protection '$DATA_PROTECTION' must be NONE, SIGN or ENCRYPT" >&2; exit 2; }
command -v openssl >/dev/null || { echo "error: make_keystore.sh: openssl is not installed (Debian: apt-get install openssl)" >&2; exit 2; }

FQN=$NS/$NODE
NOW=$(date -u +%Y-%m-%dT%H:%M:%S)
LATER=$(date -u -d '+10 years' +%Y-%m-%dT%H:%M:%S)
mkdir -p "$KS"/public "$KS"/private "$KS"/enclaves
KS=$(cd "$KS" && pwd)

# --- the CA (identity and permissions CA are one, as in sros2) -----------------------------
if [ ! -f "$KS/private/ca.key.pem" ]; then
  openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$KS/private/ca.key.pem"
  openssl req -x509 -new -sha256 -days 3650 -key "$KS/private/ca.key.pem" \
    -subj "/CN=rov_thrust_allocator keystore CA" \
    -addext "basicConstraints=critical,CA:TRUE" \
    -out "$KS/public/ca.cert.pem"
  for role in identity_ca permissions_ca; do
    ln -sf ca.cert.pem "$KS/public/$role.cert.pem"
    ln -sf ca.key.pem "$KS/private/$role.key.pem"
  done
fi

sign() { # sign IN.xml OUT.p7s: S/MIME, detached, text, SHA-256, by the permissions CA
  openssl smime -sign -text -md sha256 -in "$1" -out "$2" \
    -signer "$KS/public/permissions_ca.cert.pem" -inkey "$KS/private/permissions_ca.key.pem"
}

# --- governance (sros2's default, over DMIN..DMAX, data protection as given) -----------------------------------------
cat > "$KS/enclaves/governance.xml" <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
    xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id_range>
          <min>$DMIN</min>
          <max>$DMAX</max>
        </id_range>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>$DATA_PROTECTION</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
EOF
sign "$KS/enclaves/governance.xml" "$KS/enclaves/governance.p7s"

# --- the policy ----------------------------------------------------------------------------
ALL_SERVICES="get_parameters get_parameter_types set_parameters set_parameters_atomically list_parameters describe_parameters"
READ_SERVICES="get_parameters get_parameter_types list_parameters describe_parameters"
OUTPUTS="rt$NS/thrust_command rt$NS/allocation_status rt$NS/achieved_wrench rt/diagnostics rt$NS/thrusters/*/cmd_thrust"
COMMON="ros_discovery_info rt/parameter_events rt/rosout"
requests() { for s in $1; do printf 'rq%s/%sRequest ' "$FQN" "$s"; done; }
replies() { for s in $1; do printf 'rr%s/%sReply ' "$FQN" "$s"; done; }
topics() { for t in "$@"; do printf '            <topic>%s</topic>\n' "$t"; done; }

# enclave NAME "PUBLISH TOPICS" "SUBSCRIBE TOPICS"
enclave() {
  local name=$1 dir="$KS/enclaves$1"
  mkdir -p "$dir"
  if [ ! -f "$dir/key.pem" ]; then
    # PKCS#8 ("BEGIN PRIVATE KEY"), as sros2 writes it (RustDDS reads no other form).
    openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$dir/key.pem"
    # "/" in the CN is escaped for -subj; the subject is CN=<enclave>, as sros2's.
    openssl req -new -sha256 -key "$dir/key.pem" -subj "/CN=${name//\//\\/}" -out "$dir/req.pem"
    openssl x509 -req -sha256 -days 3650 -in "$dir/req.pem" -CA "$KS/public/identity_ca.cert.pem" \
      -CAkey "$KS/private/identity_ca.key.pem" -set_serial "0x$(openssl rand -hex 8)" \
      -out "$dir/cert.pem" 2>/dev/null
    rm -f "$dir/req.pem"
  fi
  # shellcheck disable=SC2086 # the topic lists are word lists by design (no spaces in names)
  cat > "$dir/permissions.xml" <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
    xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$name">
      <subject_name>CN=$name</subject_name>
      <validity>
        <not_before>$NOW</not_before>
        <not_after>$LATER</not_after>
      </validity>
      <allow_rule>
        <domains>
          <id_range>
            <min>$DMIN</min>
            <max>$DMAX</max>
          </id_range>
        </domains>
        <publish>
          <topics>
$(topics $2)
          </topics>
        </publish>
        <subscribe>
          <topics>
$(topics $3)
          </topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
EOF
  sign "$dir/permissions.xml" "$dir/permissions.p7s"
  cp "$KS/enclaves/governance.p7s" "$dir/governance.p7s"
  cp -L "$KS/public/identity_ca.cert.pem" "$dir/identity_ca.cert.pem"
  cp -L "$KS/public/permissions_ca.cert.pem" "$dir/permissions_ca.cert.pem"
  echo "$dir"
}

enclave "$FQN" \
  "$OUTPUTS $(replies "$ALL_SERVICES") $COMMON" \
  "rt$NS/wrench rt$NS/robot_description rt$NS/battery_state rt/clock $(requests "$ALL_SERVICES") $COMMON"
enclave /topside \
  "rt$NS/wrench $(requests "$ALL_SERVICES") $COMMON" \
  "$OUTPUTS $(replies "$ALL_SERVICES") $COMMON"
enclave /observer \
  "$(requests "$READ_SERVICES") $COMMON" \
  "$OUTPUTS $(replies "$READ_SERVICES") $COMMON"
