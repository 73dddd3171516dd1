# One learner and N actors on one Docker host.
#
#   deploy/docker/build-images.sh                      # wbc-base, wbc-learner, wbc-actor (no registry)
#   mkdir -p deploy/secrets                           # the shared token (>= 16 printable chars),
#   head -c 24 /dev/urandom | od -An -tx1 | tr -d ' \n' > deploy/secrets/wbc_token
#   chmod 600 deploy/secrets/wbc_token; sudo chown 10001 deploy/secrets/wbc_token
#   docker compose -f deploy/docker-compose.yml up --scale actor=8 --exit-code-from learner
#   docker compose -f deploy/docker-compose.yml down      # add -v to delete the run volume too
# (`docker-compose` instead of `docker compose` where only Compose v1 is installed, as on the
# project's machines.)
#
# The token reaches both services as a compose secret (bind-mounted at /run/secrets/wbc_token);
# the containers run as uid 10001, so the file must be readable by that uid: chown as above, or
# chmod 644 where you cannot chown (wbc then warns that the file is group/world-readable).
# WBC_TOKEN_FILE overrides the path. `--exit-code-from learner` stops the actors when training
# ends (they would otherwise keep trying to reconnect) but also stops everything if any
# container exits; use `up -d` and watch `logs -f learner` to keep going without a lost actor.
#
# Knobs (environment or an .env file next to this file):
#   WBC_IMAGE_TAG   image tag (latest)             WBC_ENVS       envs per actor (4)
#   WBC_CONFIG      run config on the host (./configs/compose.toml: 100 short iterations)
#   WBC_LEARNER_PUBLISH   host side of the learner's gRPC port (127.0.0.1:50051:50051; the smoke
#                   test uses 127.0.0.1::50051, an ephemeral port, to coexist with other runs)
#
# Works with docker-compose 1.29 (this machine) and the `docker compose` v2 plugin.

services:
  learner:
    image: wbc-learner:${WBC_IMAGE_TAG:-latest}
    # --bind is also in the config (0.0.0.0:50051); a non-loopback bind refuses to start without
    # a token, which is what --token supplies.
    command:
      - wbc
      - learner
      - --config
      - /configs/compose.toml
      - --token
      - file:/run/secrets/wbc_token
    secrets:
      - wbc_token
    volumes:
      - ${WBC_CONFIG:-./configs/compose.toml}:/configs/compose.toml:ro
      # Checkpoints, TensorBoard logs, the exported policy. A restarted learner (restart policy
      # below, or `up` again) resumes from the newest valid checkpoint here.
      - wbc-runs:/var/lib/wbc/runs
    ports:
      - ${WBC_LEARNER_PUBLISH:-127.0.0.1:50051:50051}
    # Crash -> restart and resume from the checkpoint; a finished run (exit 0) stays down.
    restart: on-failure
    # Ready once the gRPC port accepts connections (bash's /dev/tcp: the image has no curl/nc).
    healthcheck:
      test: ["CMD", "bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/50051"]
      interval: 5s
      timeout: 3s
      retries: 60
      start_period: 10s
    stop_grace_period: 20s

  actor:
    image: wbc-actor:${WBC_IMAGE_TAG:-latest}
    # Scaled with --scale actor=N. Actors may start before the learner listens, join while it
    # trains or come back after it restarts: they reconnect with backoff and re-register, and a
    # sync-mode learner waits for the live actors (cluster.straggler_timeout_s) and drops silent
    # ones (cluster.actor_timeout_s).
    command:
      - wbc-actor
      - --learner
      - http://learner:50051
      - --token
      - file:/run/secrets/wbc_token
      - --envs
      - "${WBC_ENVS:-4}"
      - --threads
      - "1"
    secrets:
      - wbc_token
    depends_on:
      - learner
    # A crashed actor comes back; one stopped on purpose (docker stop/kill) stays down.
    restart: on-failure
    stop_grace_period: 5s

secrets:
  wbc_token:
    file: ${WBC_TOKEN_FILE:-./secrets/wbc_token}

volumes:
  wbc-runs:
