#!/usr/bin/env python3
"""Checks a secure compose file (the output of `docker-compose -f F config` on stdin): every container
mounts the generated security folder read-only at /opt/dvslam/security, has DVSLAM_SECURITY_DIR, and
either names an identity that was generated or runs dvslam-launch on a secure deployment file.
usage: docker-compose -f F config | check_secure_compose.py SECURITY_DIR SOURCE_DIR"""
import os
import sys

import yaml

sec, src = sys.argv[1], sys.argv[2]
bad = []
services = yaml.safe_load(sys.stdin)["services"]
for name, svc in services.items():
    env = svc.get("environment", {})
    if env.get("DVSLAM_SECURITY_DIR") != "/opt/dvslam/security":
        bad.append(f"{name}: DVSLAM_SECURITY_DIR is not /opt/dvslam/security")
    mounts = []
    for v in svc.get("volumes", []):
        if isinstance(v, dict):
            mounts.append((v.get("source"), v.get("target"), bool(v.get("read_only"))))
        else:
            parts = v.split(":")
            mounts.append((parts[0], parts[1] if len(parts) > 1 else "", len(parts) > 2 and "ro" in parts[2].split(",")))
    sec_mounts = [m for m in mounts if m[1] == "/opt/dvslam/security"]
    if not sec_mounts:
        bad.append(f"{name}: the security folder is not mounted")
    for source, _, ro in sec_mounts:
        if os.path.realpath(source) != os.path.realpath(sec) or not ro:
            bad.append(f"{name}: mounts {source} ({'ro' if ro else 'rw'}), expected {sec} read-only")
    ident = env.get("DVSLAM_SECURITY_IDENTITY")
    cmd = svc.get("command", [])
    if ident:
        for suffix in ("_cert.pem", "_key.pem", "_permissions.p7s"):
            if not os.path.exists(os.path.join(sec, ident + suffix)):
                bad.append(f"{name}: identity {ident} has no {ident}{suffix}")
    elif not (cmd[:1] == ["dvslam-launch"] and len(cmd) > 1 and cmd[1].startswith("deploy/secure/")
              and os.path.exists(os.path.join(src, cmd[1]))):
        bad.append(f"{name}: no DVSLAM_SECURITY_IDENTITY and not dvslam-launch of a deploy/secure file: {cmd}")
print("; ".join(bad) if bad else f"ok ({len(services)} containers)")
sys.exit(1 if bad else 0)
