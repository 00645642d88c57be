# mocapd with a synthetic rig standing in for 8 camera detectors, and a subscriber:
#   docker compose -f docker/compose.yaml up --build
#   docker compose -f docker/compose.yaml logs -f echo      # what the subscriber sees
# The rig (`mocap synth`) publishes Keypoints2D per camera on tcp://synth:6000 and writes its
# calibration to the shared volume; mocapd subscribes, triangulates, fits and filters, and
# publishes beyond loopback, so with CURVE (keys made once by the keygen service); `mocap echo`
# shows what arrives. mocapd's ports are also published on the host's loopback: a client there
# needs /shared/keys/server.pub (`docker compose cp mocapd:/shared/keys/server.pub .`).
name: mocapd-demo

x-mocap: &mocap
  image: mocapd:latest
  volumes:
    - shared:/shared

services:
  keygen:
    <<: *mocap
    build:
      context: ..
      dockerfile: docker/Dockerfile
    entrypoint: ["sh", "-c", "mkdir -p /shared/keys && (test -f /shared/keys/server.secret || mocap keygen /shared/keys/server)"]

  synth:
    <<: *mocap
    entrypoint: ["mocap", "synth", "--loop", "--zmq", "tcp://*:6000", "--rig-out", "/shared/rig.toml"]
    healthcheck:
      test: ["CMD", "test", "-f", "/shared/rig.toml"]
      interval: 1s
      retries: 30

  mocapd:
    <<: *mocap
    command: ["--config", "/etc/mocapd/mocapd.yaml"]
    volumes:
      - shared:/shared
      - ./mocapd-compose.yaml:/etc/mocapd/mocapd.yaml:ro
    depends_on:
      keygen:
        condition: service_completed_successfully
      synth:
        condition: service_healthy
    ports:
      - "127.0.0.1:5570:5570"
      - "127.0.0.1:5571:5571"
    restart: on-failure
    stop_signal: SIGTERM

  echo:
    <<: *mocap
    entrypoint: ["mocap", "echo", "--data-endpoint", "tcp://mocapd:5570", "--control-endpoint",
                 "tcp://mocapd:5571", "--server-key", "/shared/keys/server.pub", "--interval", "5"]
    depends_on:
      - mocapd

volumes:
  shared:
