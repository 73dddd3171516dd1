# The actors: each pod simulates --envs environments on one core and streams rollouts to the
# learner. `replicas` is the size of the cluster:
#   kubectl -n wbc scale deployment/wbc-actor --replicas=16
# Actors may start before the learner, join while it trains, and survive its restarts: they
# reconnect with backoff and re-register. A sync-mode learner waits for the live actors for
# cluster.straggler_timeout_s and drops silent ones after cluster.actor_timeout_s (run.toml), so
# a deleted or evicted actor pod costs at most that.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: wbc-actor
  namespace: wbc
  labels:
    app.kubernetes.io/name: wbc
    app.kubernetes.io/part-of: wbc
    app.kubernetes.io/component: actor
spec:
  replicas: 2
  # Actors are interchangeable and stateless: replace them freely, a few at a time.
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 25%
      maxSurge: 25%
  selector:
    matchLabels:
      app.kubernetes.io/name: wbc
      app.kubernetes.io/component: actor
  template:
    metadata:
      labels:
        app.kubernetes.io/name: wbc
        app.kubernetes.io/part-of: wbc
        app.kubernetes.io/component: actor
    spec:
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      terminationGracePeriodSeconds: 10
      containers:
        - name: actor
          image: wbc-actor:latest
          imagePullPolicy: IfNotPresent
          args:
            - wbc-actor
            - --learner
            - http://wbc-learner:50051
            - --token
            - file:/var/run/secrets/wbc/token
            - --envs
            - "32"
            # Physics (rayon) and inference (libtorch) threads: match the CPU limit below.
            - --threads
            - "1"
          env:
            - name: RUST_LOG
              value: info
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
            limits:
              cpu: "1"
              memory: 2Gi
          # No probe: an actor serves nothing, and it recovers from a lost learner by itself
          # (reconnect with backoff); it exits only on a fatal error, which restarts the pod.
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: token
              mountPath: /var/run/secrets/wbc
              readOnly: true
            # sim.workspace_cache in run.toml: the sampled arm workspace, rebuilt per pod.
            - name: cache
              mountPath: /var/lib/wbc/cache
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: token
          secret:
            secretName: wbc-token
            defaultMode: 0440
        - name: cache
          emptyDir:
            sizeLimit: 1Gi
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
