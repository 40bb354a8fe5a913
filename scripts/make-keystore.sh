#!/usr/bin/env bash
# Makes a DDS Security keystore in the SROS2 layout for the formation's nodes, with
# openssl only (there is no `ros2 security` CLI here). docs/security.md explains the policy.
#
# Usage: scripts/make-keystore.sh KEYSTORE --followers F [--days D] [--enclave NAME:TOPIC,...]
#
#   KEYSTORE/public/ca.cert.pem          the one CA (identity CA = permissions CA)
#   KEYSTORE/private/ca.key.pem          its key (kept if present: re-running adds enclaves)
#   KEYSTORE/enclaves/governance.{xml,p7s}
#   KEYSTORE/enclaves/<node>/{cert.pem,key.pem,identity_ca.cert.pem,permissions_ca.cert.pem,
#                             governance.p7s,permissions.xml,permissions.p7s}
# for the enclaves /acoustic_channel, /lmi_tool, /formation_recorder and /auvN/auv_node,
# N = 0..=F. `--enclave NAME:TOPIC,...` adds one more enclave allowed to publish those DDS
# topics (tests use it for a participant without rights: `--enclave /intruder:`).
#
# Policy (governance): participants without security are let in (rclpy, echo, record), but
# every rt/ topic of the formation is write-protected: only the enclave granted it may
# publish. The lockstep topics (acoustic tx/rx) also have every submessage signed with
# origin authentication (AES-GMAC plus a MAC per receiver, so not even another reader
# holding the writer's key can forge it): a participant without keys sees them in the
# graph (discovery is not protected, so rclpy's graph checks still list them) but can
# neither read nor spoof them. The certified gains, telemetry (odometry, wrench,
# actuators, topology, link statistics) and /clock are sent in plain text so anyone can
# read them (a participant without security cannot read a signed topic); proof-carrying
# gains guard the gains' content.
set -euo pipefail

usage() { echo "usage: $0 KEYSTORE --followers F [--days D] [--enclave NAME:TOPIC,...]" >&2; exit 2; }
[[ $# -ge 1 ]] || usage
keystore=$1; shift
followers=""; days=3650; extra=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --followers) [[ $# -ge 2 ]] || { echo "error: --followers needs a number (e.g. --followers 4)" >&2; exit 2; }
                 followers=$2; shift 2 ;;
    --days) [[ $# -ge 2 ]] || { echo "error: --days needs a number of days" >&2; exit 2; }
            days=$2; shift 2 ;;
    --enclave) [[ $# -ge 2 ]] || { echo "error: --enclave needs NAME:TOPIC,... (e.g. /intruder:)" >&2; exit 2; }
               extra+=("$2"); shift 2 ;;
    *) echo "error: unknown argument '$1'" >&2; usage ;;
  esac
done
[[ "$followers" =~ ^[0-9]+$ && "$followers" -le 1000 ]] ||
  { echo "error: --followers must be a whole number 0..1000 (got '${followers}')" >&2; exit 2; }
[[ "$days" =~ ^[0-9]+$ && "$days" -ge 1 && "$days" -le 36500 ]] ||
  { echo "error: --days must be a whole number 1..36500 (got '$days')" >&2; exit 2; }
for spec in ${extra[@]+"${extra[@]}"}; do
  [[ "$spec" == *:* && "${spec%%:*}" =~ ^(/[A-Za-z_][A-Za-z0-9_]*)+$ ]] ||
    { echo "error: --enclave '$spec' must be NAME:TOPIC,... with NAME a fully qualified node name like /intruder (the list may be empty)" >&2; exit 2; }
done
command -v openssl >/dev/null || { echo "error: openssl not found (apt-get install openssl)" >&2; exit 2; }

mkdir -p "$keystore"/{public,private,enclaves}
chmod 700 "$keystore/private"
ca_cert="$keystore/public/ca.cert.pem"
ca_key="$keystore/private/ca.key.pem"
ecparams="$keystore/private/ec_parameters.pem"
[[ -f "$ecparams" ]] || openssl ecparam -name prime256v1 -out "$ecparams" 2>/dev/null
if [[ ! -f "$ca_key" ]]; then
  # RustDDS reads only unencrypted PKCS#8 keys (rustdds security/private_key.rs), hence -nodes.
  openssl req -x509 -newkey "param:$ecparams" -nodes -keyout "$ca_key" -out "$ca_cert" \
    -days "$days" -subj "/CN=formation_ca" 2>/dev/null
fi
for role in identity_ca permissions_ca; do
  ln -sf ca.cert.pem "$keystore/public/$role.cert.pem"
  ln -sf ca.key.pem "$keystore/private/$role.key.pem"
done

# S/MIME signature as RustDDS parses it (multipart/signed, PEM; as in its examples).
sign() { openssl smime -sign -in "$1" -text -out "$2" -signer "$ca_cert" -inkey "$ca_key"; }

# --- governance ------------------------------------------------------------------------
# Discovery is never protected: the lockstep topics stay visible in the ROS graph (the rclpy
# harness lists them) while their signed submessages keep readers without keys from
# matching them and writers without keys from being taken.
topic_rule() { # EXPRESSION SIGNED(true|false)
  local discovery=false protection=NONE
  if [[ $2 == true ]]; then protection=SIGN_WITH_ORIGIN_AUTHENTICATION; fi
  cat <<EOF
        <topic_rule>
          <topic_expression>$1</topic_expression>
          <enable_discovery_protection>$discovery</enable_discovery_protection>
          <enable_liveliness_protection>false</enable_liveliness_protection>
          <enable_read_access_control>false</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>$protection</metadata_protection_kind>
          <data_protection_kind>NONE</data_protection_kind>
        </topic_rule>
EOF
}
gov="$keystore/enclaves/governance.xml"
{
  cat <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>232</max></id_range></domains>
      <allow_unauthenticated_participants>true</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>SIGN</discovery_protection_kind>
      <liveliness_protection_kind>NONE</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
EOF
  topic_rule 'rt/auv*/acoustic/tx' true
  topic_rule 'rt/auv*/acoustic/rx' true
  # Plain, so rclpy reads it (tests/python/conftest.py); still only /lmi_tool may write it.
  topic_rule 'rt/formation/certified_gains' false
  topic_rule 'rt/clock' false
  topic_rule 'rt/auv*/odometry' false
  topic_rule 'rt/auv*/wrench' false
  topic_rule 'rt/auv*/actuators' false
  topic_rule 'rt/formation/topology' false
  topic_rule 'rt/formation/link_statistics' false
  # The recorder's word to the channel (how far it has stored): only it may write it.
  topic_rule 'rt/formation/recorder/stored' false
  # Everything else (rosout, parameter events and services, ros_discovery_info): open.
  cat <<EOF
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>false</enable_discovery_protection>
          <enable_liveliness_protection>false</enable_liveliness_protection>
          <enable_read_access_control>false</enable_read_access_control>
          <enable_write_access_control>false</enable_write_access_control>
          <metadata_protection_kind>NONE</metadata_protection_kind>
          <data_protection_kind>NONE</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
EOF
} >"$gov"
sign "$gov" "$keystore/enclaves/governance.p7s"

# --- enclaves ----------------------------------------------------------------------------
not_before=$(date -u +%Y-%m-%dT%H:%M:%S)
not_after=$(date -u -d "+$days days" +%Y-%m-%dT%H:%M:%S)
enclave() { # NAME TOPIC... (DDS topics the enclave may publish)
  local name=$1; shift
  [[ "$name" =~ ^(/[A-Za-z_][A-Za-z0-9_]*)+$ ]] ||
    { echo "error: enclave name '$name' is not a fully qualified ROS node name like /auv1/auv_node" >&2; exit 2; }
  local dir="$keystore/enclaves${name}"
  mkdir -p "$dir"
  if [[ ! -f "$dir/key.pem" ]]; then
    # The subject is the enclave name; the grant below names it (RustDDS compares the DER).
    openssl req -newkey "param:$ecparams" -nodes -keyout "$dir/key.pem" -out "$dir/req.pem" \
      -subj "/CN=${name//\//\\/}" 2>/dev/null
    openssl x509 -req -days "$days" -in "$dir/req.pem" -CA "$ca_cert" -CAkey "$ca_key" \
      -CAcreateserial -CAserial "$keystore/private/ca.srl" -out "$dir/cert.pem" 2>/dev/null
    rm -f "$dir/req.pem"
    chmod 600 "$dir/key.pem"
  fi
  local publish="" t
  if [[ $# -gt 0 ]]; then
    publish="        <publish><topics>"
    for t in "$@"; do publish+="<topic>$t</topic>"; done
    publish+="</topics></publish>"$'\n'
  fi
  cat >"$dir/permissions.xml" <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-Security/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="${name}">
      <subject_name>CN=${name}</subject_name>
      <validity><not_before>${not_before}</not_before><not_after>${not_after}</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>232</max></id_range></domains>
${publish}        <subscribe><topics><topic>*</topic></topics></subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
EOF
  sign "$dir/permissions.xml" "$dir/permissions.p7s"
  cp "$ca_cert" "$dir/identity_ca.cert.pem"
  cp "$ca_cert" "$dir/permissions_ca.cert.pem"
  cp "$keystore/enclaves/governance.p7s" "$dir/governance.p7s"
}

enclave /acoustic_channel 'rt/auv*/acoustic/rx' rt/clock rt/formation/topology rt/formation/link_statistics
enclave /lmi_tool rt/formation/certified_gains
enclave /formation_recorder rt/formation/recorder/stored
for ((n = 0; n <= followers; n++)); do
  enclave "/auv$n/auv_node" "rt/auv$n/acoustic/tx" "rt/auv$n/odometry" "rt/auv$n/wrench" "rt/auv$n/actuators"
done
for spec in ${extra[@]+"${extra[@]}"}; do
  name=${spec%%:*}; list=${spec#*:}
  IFS=, read -r -a topics <<<"$list"
  enclave "$name" ${topics[@]+"${topics[@]}"}
done
# Governance changed for every enclave: refresh the copies of older enclaves too.
find "$keystore/enclaves" -mindepth 2 -name governance.p7s -exec cp "$keystore/enclaves/governance.p7s" {} \;
echo "keystore $keystore: enclaves $(find "$keystore/enclaves" -name cert.pem | wc -l), domains 0..232"
