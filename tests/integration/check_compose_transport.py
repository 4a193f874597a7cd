#!/usr/bin/env python3
"""Checks the transport of a compose file (the output of `docker-compose -f F config` on stdin): every
container of ours sets DVSLAM_TRANSPORT_PROFILE and DVSLAM_DOMAIN_ID (the environment wins over a
deployment file's transport, so a container never leaves it to the file its launcher runs) and all of
them set the same profile and the same discovery server. Prints "profile P discovery D" (D: "-" for
none) so that the split pairs (robot.yml / backend.yml) can be compared.
usage: docker-compose -f F config | check_compose_transport.py NAME"""
import sys

import yaml

name = sys.argv[1]
bad, profiles, servers = [], set(), set()
for svc_name, svc in yaml.safe_load(sys.stdin)["services"].items():
    cmd = svc.get("command", [])
    if cmd[:1] == ["fast-discovery-server"]:
        continue  # not a DDS participant of ours
    env = svc.get("environment", {})
    for var in ("DVSLAM_TRANSPORT_PROFILE", "DVSLAM_DOMAIN_ID"):
        if not env.get(var):
            bad.append(f"{svc_name}: no {var}")
    profiles.add(env.get("DVSLAM_TRANSPORT_PROFILE"))
    servers.add(env.get("DVSLAM_DISCOVERY_SERVER") or "-")
if len(profiles) > 1:
    bad.append(f"containers with different profiles: {sorted(p or 'none' for p in profiles)}")
if len(servers) > 1:
    bad.append(f"containers with different discovery (servers {sorted(servers)})")
if bad:
    print(f"{name}: " + "; ".join(bad))
    sys.exit(1)
# 127.0.0.1 and the robot's DVSLAM_BACKEND name the same server (the backend host's).
print(f"profile {profiles.pop()} discovery {'server' if servers.pop() != '-' else '-'}")
