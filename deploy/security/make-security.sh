#!/usr/bin/env bash
# Creates the DDS Security material of one vehicle: an EC (P-256) CA, an identity
# certificate and key per participant, and the governance and permissions documents,
# signed by the CA (S/MIME), with per-topic grants:
#   monitor   publishes safescad_SensorSample      subscribes safescad_ActuatorCommand
#   analyse   publishes safescad_Attentiveness     subscribes safescad_SensorSample
#   plan      publishes safescad_Plan              subscribes safescad_Attentiveness, safescad_ControllerTable,
#                                                             safescad_ActuatorCommand
#   execute   publishes safescad_ActuatorCommand   subscribes safescad_Plan, safescad_Attentiveness
#   adapt     publishes safescad_RateEstimate,     subscribes safescad_Attentiveness, safescad_ActuatorCommand,
#                       safescad_ControllerTable              safescad_ControllerTable, safescad_Plan
#                       (run-time adaptation, docs/adaptation.md; its tables are signed as well)
#   operator  publishes safescad_ControllerTable   subscribes everything (the synthesis/operator identity)
# Everything else is denied (<default>DENY</default>); unauthenticated participants are
# not admitted; discovery, liveliness and data are encrypted.
#
# usage: make-security.sh OUTDIR [--readonly NAME]... [--days N] [--org ORG]
#   --readonly NAME  also an identity NAME that may subscribe to everything and publish
#                    nothing (monitoring tools; the tests' "valid certificate, no grant")
# Output: OUTDIR/ca.pem (CA certificate; the private key is OUTDIR/private/ca.key: keep it
# off the vehicle), OUTDIR/identities/NAME.pem + NAME.key, OUTDIR/governance.p7s,
# OUTDIR/permissions.p7s (+ the unsigned .xml for reading). deploy/cyclonedds/secure.xml
# reads them from $SAFESCAD_SECURITY_DIR with identity $SAFESCAD_IDENTITY.
set -euo pipefail
set -f  # topic names such as "*" are not file globs

die() { echo "make-security.sh: $*" >&2; exit 2; }
[ $# -ge 1 ] || die "usage: make-security.sh OUTDIR [--readonly NAME]... [--days N] [--org ORG]"
out=$1; shift
days=3650
org=Safe-SCAD
readonly_ids=()
while [ $# -gt 0 ]; do
  case $1 in
    --readonly) [ $# -ge 2 ] || die "--readonly needs a name"; readonly_ids+=("$2"); shift 2 ;;
    --days) [ $# -ge 2 ] || die "--days needs a number"; days=$2; shift 2 ;;
    --org) [ $# -ge 2 ] || die "--org needs a name"; org=$2; shift 2 ;;
    *) die "unknown option '$1'" ;;
  esac
done
[[ $days =~ ^[0-9]+$ ]] && [ "$days" -gt 0 ] || die "--days '$days' is not a positive number"
for n in "${readonly_ids[@]}"; do [[ $n =~ ^[a-z][a-z0-9-]*$ ]] || die "--readonly '$n': use lower-case letters, digits, '-'"; done
command -v openssl >/dev/null || die "openssl not found (apt-get install openssl)"
[ -e "$out/private/ca.key" ] && die "$out already holds a CA; remove it first or choose another directory"

mkdir -p "$out/identities" "$out/private"
chmod 700 "$out/private"
subject() { echo "CN=$1,O=$org,C=DE"; }   # as written in the permissions document
subj_opt() { echo "/C=DE/O=$org/CN=$1"; }  # the same name for openssl -subj

openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -sha256 -days "$days" \
  -keyout "$out/private/ca.key" -out "$out/ca.pem" -subj "$(subj_opt "$org CA")" 2>/dev/null
chmod 600 "$out/private/ca.key"

ids=(monitor analyse plan execute adapt operator "${readonly_ids[@]}")
for n in "${ids[@]}"; do
  openssl req -new -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -sha256 \
    -keyout "$out/identities/$n.key" -out "$out/private/$n.csr" -subj "$(subj_opt "$n")" 2>/dev/null
  openssl x509 -req -in "$out/private/$n.csr" -CA "$out/ca.pem" -CAkey "$out/private/ca.key" -CAcreateserial \
    -sha256 -days "$days" -out "$out/identities/$n.pem" 2>/dev/null
  chmod 600 "$out/identities/$n.key"
done

cat > "$out/governance.xml" <<GOV
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>230</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
GOV

not_before=$(date -u -d '-1 day' +%Y-%m-%dT%H:%M:%S)
not_after=$(date -u -d "+$days days" +%Y-%m-%dT%H:%M:%S)
topics() { for t in "$@"; do printf '<topic>%s</topic>' "$t"; done; }
grant() {  # name "publish topics" "subscribe topics"
  local pub="" sub=""
  [ -n "$2" ] && pub="<publish><topics>$(topics $2)</topics></publish>"
  [ -n "$3" ] && sub="<subscribe><topics>$(topics $3)</topics></subscribe>"
  cat <<GRANT
    <grant name="$1">
      <subject_name>$(subject "$1")</subject_name>
      <validity><not_before>$not_before</not_before><not_after>$not_after</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>230</max></id_range></domains>
        $pub
        $sub
      </allow_rule>
      <default>DENY</default>
    </grant>
GRANT
}
{
  echo '<?xml version="1.0" encoding="UTF-8"?>'
  echo '<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">'
  echo '  <permissions>'
  grant monitor  "safescad_SensorSample"    "safescad_ActuatorCommand"
  grant analyse  "safescad_Attentiveness"   "safescad_SensorSample"
  grant plan     "safescad_Plan"            "safescad_Attentiveness safescad_ControllerTable safescad_ActuatorCommand"
  grant execute  "safescad_ActuatorCommand" "safescad_Plan safescad_Attentiveness"
  grant adapt    "safescad_RateEstimate safescad_ControllerTable" \
                 "safescad_Attentiveness safescad_ActuatorCommand safescad_ControllerTable safescad_Plan"
  grant operator "safescad_ControllerTable" "*"
  for n in "${readonly_ids[@]}"; do grant "$n" "" "*"; done
  echo '  </permissions>'
  echo '</dds>'
} > "$out/permissions.xml"

for doc in governance permissions; do
  openssl smime -sign -in "$out/$doc.xml" -text -out "$out/$doc.p7s" \
    -signer "$out/ca.pem" -inkey "$out/private/ca.key" 2>/dev/null
done
echo "make-security.sh: CA, identities (${ids[*]}), governance.p7s and permissions.p7s in $out"
