#!/usr/bin/env bash
# Creates the DDS Security material for a dvslam deployment (Fast DDS builtin plugins: PKI-DH
# authentication, Access-Permissions access control, AES-GCM-GMAC crypto):
#   identity_ca.pem / permissions_ca.pem   the CA (one CA plays both roles here)
#   <identity>_cert.pem, <identity>_key.pem  one certificate per service role, signed by the CA
#   governance.xml -> governance.p7s       discovery, liveliness and topics protected; payloads encrypted;
#                                           unauthenticated participants are not allowed to join
#   <identity>_permissions.xml -> .p7s     what each role may publish / subscribe (default DENY)
# Services select their identity with transport.security_identity (default: the instance name) and the
# folder with transport.security_dir or $DVSLAM_SECURITY_DIR.
#
# Identities (what each may publish / subscribe is in the PUB/SUB tables below, taken from the
# services' code and common/transport topics.hpp):
#   camera_capture odometry_bridge feature_frontend place_recognition
#   estimator_<instance>   one per estimator instance of --estimators (only rt/dvslam/<instance>/...)
#   estimator              any instance (rt/dvslam/*/pose|map|diagnostics); for custom deployments
#   evaluator              the launcher's evaluator: reads what it evaluates, writes nothing
#   observer               certified, may only publish/read status (the tests' insider without rights)
# Re-running keeps the CA and existing keys and re-signs governance and permissions. Keys stay in
# OUT_DIR (mode 600): generate it outside the repository (e.g. out/security, which ./dvslam demo
# --secure does) and never commit it.
#
# usage: deploy/security/make_security.sh OUT_DIR [--days N] [--domain-max N] [--estimators "ekf seif ..."]
set -euo pipefail

usage() { sed -n '2,25p' "$0" | sed 's/^# \{0,1\}//'; }
[[ $# -ge 1 ]] || { usage; exit 1; }
case "$1" in -h|--help) usage; exit 0 ;; esac
OUT="$1"; shift
DAYS=3650
DOMAIN_MAX=232
ESTIMATORS="ekf svsf asvsf eif seif"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --days) DAYS="$2"; shift ;;
    --domain-max) DOMAIN_MAX="$2"; shift ;;
    --estimators) ESTIMATORS="$2"; shift ;;
    *) echo "make_security.sh: unknown option $1" >&2; exit 1 ;;
  esac
  shift
done
command -v openssl >/dev/null || { echo "make_security.sh: openssl is required (apt-get install openssl)" >&2; exit 1; }
mkdir -p "$OUT"
cd "$OUT"
umask 077

ORG="dvslam"
# --- the CA -----------------------------------------------------------------------------------------
if [[ ! -f ca_key.pem ]]; then
  openssl ecparam -name prime256v1 -genkey -noout -out ca_key.pem 2>/dev/null
  openssl req -x509 -new -key ca_key.pem -sha256 -days "$DAYS" -subj "/C=US/O=$ORG/CN=dvslam CA" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign,digitalSignature" -out ca_cert.pem
fi
cp ca_cert.pem identity_ca.pem
cp ca_cert.pem permissions_ca.pem

# --- roles: identity -> publish topics | subscribe topics ------------------------------------------
# DDS topic names (ROS 2 convention rt/...), exactly the endpoints each service creates; '*' (fnmatch)
# only where the instance name is not known in advance (the generic estimator identity).
CAM="rt/dvslam/camera/left/image_raw rt/dvslam/camera/right/image_raw rt/dvslam/camera/left/camera_info rt/dvslam/camera/right/camera_info"
declare -A PUB SUB
# camera_capture: images, camera infos, ground truth (synthetic source); features only with pace: consumer.
PUB[camera_capture]="$CAM rt/dvslam/camera/extrinsics rt/dvslam/ground_truth/pose rt/dvslam/status"
SUB[camera_capture]="rt/dvslam/features"
PUB[odometry_bridge]="rt/dvslam/odom rt/dvslam/status"
SUB[odometry_bridge]=""
PUB[feature_frontend]="rt/dvslam/features rt/dvslam/visual_odom rt/dvslam/status"
SUB[feature_frontend]="$CAM rt/dvslam/camera/extrinsics rt/dvslam/odom"
PUB[place_recognition]="rt/dvslam/place/match rt/dvslam/status"
SUB[place_recognition]="rt/dvslam/features rt/dvslam/odom"
# estimator: ground truth only for initial_pose_from_ground_truth (the evaluation convention).
EST_SUB="rt/dvslam/odom rt/dvslam/features rt/dvslam/place/match rt/dvslam/ground_truth/pose"
EVAL_SUB="rt/dvslam/ground_truth/pose rt/dvslam/camera/extrinsics rt/dvslam/status rt/dvslam/features"
for inst in $ESTIMATORS; do
  [[ $inst =~ ^[A-Za-z0-9_]+$ ]] || { echo "make_security.sh: bad estimator instance '$inst'" >&2; exit 1; }
  PUB[estimator_$inst]="rt/dvslam/$inst/pose rt/dvslam/$inst/map rt/dvslam/$inst/diagnostics rt/dvslam/status"
  SUB[estimator_$inst]="$EST_SUB"
  EVAL_SUB="$EVAL_SUB rt/dvslam/$inst/pose rt/dvslam/$inst/map rt/dvslam/$inst/diagnostics"
done
PUB[estimator]="rt/dvslam/*/pose rt/dvslam/*/map rt/dvslam/*/diagnostics rt/dvslam/status"
SUB[estimator]="$EST_SUB"
# '*' also matches "ground_truth": a deny rule (checked before the allow rule) keeps it from
# publishing the ground truth.
declare -A DENY_PUB
DENY_PUB[estimator]="rt/dvslam/ground_truth/pose"
# The launcher's evaluator: reads what it evaluates (of the --estimators instances), writes nothing.
PUB[evaluator]=""
SUB[evaluator]="$EVAL_SUB"
# A certified participant that may only publish status (used by the tests as an insider without rights).
PUB[observer]="rt/dvslam/status"
SUB[observer]="rt/dvslam/status"

topics_xml() {
  local t
  for t in $1; do printf '            <topic>%s</topic>\n' "$t"; done
}

# Valid from a day ago: a robot whose clock lags the machine that signed still accepts the grants.
NOW=$(date -u -d "-1 day" +%Y-%m-%dT%H:%M:%S)
UNTIL=$(date -u -d "+$DAYS days" +%Y-%m-%dT%H:%M:%S)

for id in "${!PUB[@]}"; do
  if [[ ! -f ${id}_key.pem ]]; then
    openssl ecparam -name prime256v1 -genkey -noout -out "${id}_key.pem" 2>/dev/null
    openssl req -new -key "${id}_key.pem" -subj "/C=US/O=$ORG/CN=$id" -out "${id}.csr"
    openssl x509 -req -in "${id}.csr" -CA ca_cert.pem -CAkey ca_key.pem -CAcreateserial -sha256 -days "$DAYS" \
      -out "${id}_cert.pem" 2>/dev/null
    rm -f "${id}.csr"
  fi
  {
    echo '<?xml version="1.0" encoding="UTF-8"?>'
    echo '<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-Security/20170801/omg_shared_ca_permissions.xsd">'
    echo '  <permissions>'
    echo "    <grant name=\"${id}_grant\">"
    echo "      <subject_name>CN=$id,O=$ORG,C=US</subject_name>"
    echo "      <validity><not_before>$NOW</not_before><not_after>$UNTIL</not_after></validity>"
    if [[ -n "${DENY_PUB[$id]:-}" ]]; then
      echo '      <deny_rule>'
      echo "        <domains><id_range><min>0</min><max>$DOMAIN_MAX</max></id_range></domains>"
      echo '        <publish><topics>'; topics_xml "${DENY_PUB[$id]}"; echo '        </topics></publish>'
      echo '      </deny_rule>'
    fi
    echo '      <allow_rule>'
    echo "        <domains><id_range><min>0</min><max>$DOMAIN_MAX</max></id_range></domains>"
    if [[ -n "${PUB[$id]}" ]]; then
      echo '        <publish><topics>'; topics_xml "${PUB[$id]}"; echo '        </topics></publish>'
    fi
    if [[ -n "${SUB[$id]}" ]]; then
      echo '        <subscribe><topics>'; topics_xml "${SUB[$id]}"; echo '        </topics></subscribe>'
    fi
    echo '      </allow_rule>'
    echo '      <default>DENY</default>'
    echo '    </grant>'
    echo '  </permissions>'
    echo '</dds>'
  } > "${id}_permissions.xml"
  openssl smime -sign -in "${id}_permissions.xml" -text -out "${id}_permissions.p7s" \
    -signer permissions_ca.pem -inkey ca_key.pem
done

cat > governance.xml <<GOV
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-Security/20170801/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>$DOMAIN_MAX</max></id_range></domains>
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
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
GOV
openssl smime -sign -in governance.xml -text -out governance.p7s -signer permissions_ca.pem -inkey ca_key.pem
chmod 644 ./*.pem ./*.p7s ./*.xml 2>/dev/null || true
chmod 600 ./*_key.pem
echo "make_security.sh: wrote the CA, ${#PUB[@]} identities, governance and permissions to $OUT" >&2
