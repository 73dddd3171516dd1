# The run config (configs/default.toml, the paper's task and the real training run) with the
# paths and addresses of the pods. The learner reads it (--config /etc/wbc/run.toml) and sends the
# [sim] part to every actor at registration, so actors need no copy. The learner reads it once at
# start: after editing, `kubectl -n wbc rollout restart deployment/wbc-learner` (it resumes from
# its checkpoint; a changed config changes the config hash recorded in new checkpoints).
apiVersion: v1
kind: ConfigMap
metadata:
  name: wbc-run-config
  namespace: wbc
  labels:
    app.kubernetes.io/part-of: wbc
data:
  run.toml: |
    [sim]
    robot = "builtin:alma"          # or a path to a robot.toml next to its URDF
    workspace_cache = "/var/lib/wbc/cache"   # an emptyDir in the actor pods

    [sim.terrain]
    num_rows = 10                   # difficulty levels
    num_cols = 20                   # kinds, by the proportions below
    seed = 0

    [sim.bank]
    drops_per_tile = 2              # initial-state drops per terrain tile

    [sim.task]
    episode_length = 12.0           # s, three 4 s commands
    command_period = 4.0
    tracking_window = 2.0
    cube_side = 0.3

    [sim.task.randomization]
    ee_mass = true
    ee_mass_range = [0.0, 2.0]
    ee_force = true
    base_push = true

    [sim.task.curriculum]
    enabled = true
    max_init_level = 5

    [train]
    seed = 1
    device = "cpu"                  # "cuda" when libtorch sees a GPU
    num_threads = 1                 # libtorch threads of the learner (the actors use the other core)

    [train.model]
    actor_hidden_dims = [512, 256, 128]
    critic_hidden_dims = [512, 256, 128]
    activation = "elu"

    [train.ppo]
    num_steps_per_env = 24
    num_learning_epochs = 5
    num_mini_batches = 4
    learning_rate = 1e-3
    entropy_coef = 0.005

    [train.runner]
    max_iterations = 1500
    save_interval = 50
    keep_last = 5

    [cluster]
    mode = "sync"                   # or "async" (bounded policy lag)
    max_policy_lag = 1
    # An iteration waits this long after its first chunk for the other actors' chunks; an actor
    # silent this long is dropped (a deleted or evicted actor pod costs at most this).
    straggler_timeout_s = 60.0
    actor_timeout_s = 120.0
    bind = "0.0.0.0:50051"          # the Service's grpc port; a non-loopback bind requires the token
    metrics_bind = "0.0.0.0:9090"   # Prometheus /metrics (the Service's metrics port)
    run_dir = "/var/lib/wbc/runs/default"   # on the wbc-runs PersistentVolumeClaim
    envs_per_actor = 32             # only `train --local` reads this; actor pods pass --envs
    actor_threads = 1
