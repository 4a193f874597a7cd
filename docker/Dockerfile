# dvslam image. Build stage: Debian 12 with exactly the steps of ./dvslam (deps, then build); runtime
# stage: slim Debian 12 with the runtime packages (./dvslam deps --runtime), the programs and deploy/.
#   docker build -f docker/Dockerfile -t dvslam .
#   docker compose -f deploy/compose/single-host.yml up
FROM debian:12 AS build
WORKDIR /src
COPY . /src
RUN ./dvslam deps \
 && DVSLAM_SKIP_DEPS=1 ./dvslam build -- -DDVSLAM_BUILD_TESTS=OFF -DDVSLAM_BUILD_BENCHMARKS=OFF

FROM debian:12-slim AS runtime
COPY dvslam /opt/dvslam/dvslam
RUN /opt/dvslam/dvslam deps --runtime && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/build/bin/ /opt/dvslam/bin/
COPY --from=build /src/deploy/ /opt/dvslam/deploy/
COPY --from=build /src/build/share/ /opt/dvslam/build/share/
ENV PATH=/opt/dvslam/bin:$PATH \
    DVSLAM_QOS_FILE=/opt/dvslam/deploy/qos.xml
WORKDIR /opt/dvslam
# Each compose service runs one program; the default runs the whole local deployment.
CMD ["dvslam-launch", "deploy/local.yaml", "--out", "/data/out"]
