# dvslam image from a clean checkout (what users run; ~25 min on 2 cores):
#   docker build -f docker/Dockerfile -t dvslam .
#   docker run --rm -v dvslam-data:/data dvslam           # the demo; summary in the volume, out/demo/
#   docker-compose -f deploy/compose/single-host.yml up   # one container per service
# Build stage: Debian 12 with exactly the steps of ./dvslam (deps, then build), then the runtime files
# that ldd lists for the programs (docker/runtime_files.sh collect). Runtime stage: debian:12-slim plus
# those files only, no package installed. docker/Dockerfile.prebuilt makes the same runtime stage from
# a host build instead (tests/docker, developers: docker/build_from_host.sh).
FROM debian:12 AS build
WORKDIR /src
COPY . /src
RUN ./dvslam deps \
 && DVSLAM_SKIP_DEPS=1 ./dvslam build -- -DDVSLAM_BUILD_TESTS=OFF -DDVSLAM_BUILD_BENCHMARKS=OFF \
 && docker/runtime_files.sh collect build /stage

# The staged libraries the base already has are dropped; every program must resolve.
FROM debian:12-slim AS assemble
COPY --from=build /stage /stage
RUN /stage/opt/dvslam/libexec/runtime_files.sh prune /stage

# ---- runtime stage: identical in docker/Dockerfile.prebuilt (integration.deploy_files checks) ----
FROM debian:12-slim AS runtime
COPY --from=assemble /stage/ /
RUN ldconfig && /opt/dvslam/libexec/runtime_files.sh check
ENV PATH=/opt/dvslam/bin:$PATH \
    DVSLAM_QOS_FILE=/opt/dvslam/deploy/qos.xml
WORKDIR /opt/dvslam
VOLUME ["/data"]
# Each compose service runs one program; with no arguments the image runs the demo: the whole local
# deployment (two laps of the synthetic world, EKF, SEIF and ASVSF) and writes /data/out/demo/summary.json.
# Over UDP on loopback unless DVSLAM_TRANSPORT_PROFILE says otherwise: its 8 participants' shared-memory
# segments (16 MB each) do not fit docker's default /dev/shm of 64 MB (they die of SIGBUS); with
# --ipc host or --shm-size 512m, -e DVSLAM_TRANSPORT_PROFILE=dvslam_local runs it as on the host.
CMD ["sh", "-c", "exec env DVSLAM_TRANSPORT_PROFILE=\"${DVSLAM_TRANSPORT_PROFILE:-dvslam_loopback}\" dvslam-launch deploy/local.yaml --demo --out /data/out/demo"]
