# mocapd on Debian bookworm, built with the same commands CI runs (scripts/install-deps.sh,
# scripts/build.sh; scripts/test.sh adds ctest: pass --build-arg RUN_TESTS=1 to run it here).
#   docker build -f docker/Dockerfile -t mocapd .
#   docker run --rm --network host mocapd                      # the embedded default, on loopback
# One stage: the build dependencies (OpenCV, Ceres, libtorch, ZeroMQ, ...) are also the
# runtime libraries, and keeping them avoids a second, hand-kept package list drifting from CI.
FROM debian:bookworm

ENV DEBIAN_FRONTEND=noninteractive
WORKDIR /src

# Dependencies first, so source edits do not reinstall them.
COPY scripts/install-deps.sh scripts/install-deps.sh
RUN bash scripts/install-deps.sh && rm -rf /var/lib/apt/lists/*

COPY . .
ARG RUN_TESTS=0
RUN rm -rf build \
 && bash scripts/build.sh \
 && if [ "$RUN_TESTS" = "1" ]; then ctest --test-dir build --output-on-failure -j "$(nproc)"; fi \
 && cmake --install build --prefix /usr/local \
 && install -D -m 644 docs/protocol.md /usr/local/share/doc/mocapd/protocol.md

RUN useradd --system --create-home --home-dir /var/lib/mocapd mocapd \
 && mkdir -p /shared && chown mocapd /shared
USER mocapd
WORKDIR /var/lib/mocapd
ENV MOCAPD_DATA_DIR=/usr/local/share/mocapd/data \
    MOCAPD_MODELS_DIR=/usr/local/share/mocapd/models
EXPOSE 5570 5571
# The embedded default binds loopback, which other containers cannot reach: give a config that
# binds tcp://*:5570 with CURVE keys (docker/compose.yaml does), or run with --network host.
ENTRYPOINT ["mocapd"]
