# The learner: one replica (it owns the run dir and the training state), PPO on CPU, the gRPC
# server the actors connect to. Recreate, not RollingUpdate: two learners must never run at once
# (they would both write the ReadWriteOnce run dir and split the actors).
#
# A learner that finishes max_iterations exports the policy and exits 0; a Deployment restarts
# it, and the restarted one resumes at the last iteration, exports again and exits again (the pod
# shows CrashLoopBackOff). Scale it to 0 when the run is done:
#   kubectl -n wbc scale deployment/wbc-learner deployment/wbc-actor --replicas=0
apiVersion: apps/v1
kind: Deployment
metadata:
  name: wbc-learner
  namespace: wbc
  labels:
    app.kubernetes.io/name: wbc
    app.kubernetes.io/part-of: wbc
    app.kubernetes.io/component: learner
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: wbc
      app.kubernetes.io/component: learner
  template:
    metadata:
      labels:
        app.kubernetes.io/name: wbc
        app.kubernetes.io/part-of: wbc
        app.kubernetes.io/component: learner
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9090"
        prometheus.io/path: /metrics
    spec:
      # No Kubernetes API access needed.
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        # Makes the PVC writable and the token file readable for uid 10001 (group 10001).
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      terminationGracePeriodSeconds: 30
      containers:
        - name: learner
          image: wbc-learner:latest
          # IfNotPresent: works with images loaded into the nodes (kind load, docker save |
          # ctr import) as well as with a registry (see README.md).
          imagePullPolicy: IfNotPresent
          # args, not command: the image's ENTRYPOINT (tini) stays PID 1 and forwards SIGTERM.
          args:
            - wbc
            - learner
            - --config
            - /etc/wbc/run.toml
            - --token
            - file:/var/run/secrets/wbc/token
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
            - name: metrics
              containerPort: 9090
              protocol: TCP
          env:
            - name: RUST_LOG
              value: info
          resources:
            requests:
              cpu: "1"
              memory: 2Gi
            limits:
              cpu: "2"
              memory: 4Gi
          # The port is bound after the trainer is built (or resumed from a checkpoint), so a
          # connection that succeeds means the learner is up. startupProbe gives a slow resume
          # from a large checkpoint on a slow volume up to 5 minutes.
          startupProbe:
            tcpSocket:
              port: grpc
            periodSeconds: 5
            failureThreshold: 60
          livenessProbe:
            tcpSocket:
              port: grpc
            periodSeconds: 15
            timeoutSeconds: 5
            failureThreshold: 4
          readinessProbe:
            tcpSocket:
              port: grpc
            periodSeconds: 10
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: run-config
              mountPath: /etc/wbc
              readOnly: true
            - name: token
              mountPath: /var/run/secrets/wbc
              readOnly: true
            - name: runs
              mountPath: /var/lib/wbc/runs
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: run-config
          configMap:
            name: wbc-run-config
        - name: token
          secret:
            secretName: wbc-token
            # Group-readable for fsGroup 10001 (wbc logs a warning that the file is readable by
            # its group; in a pod that group is the pod's own).
            defaultMode: 0440
        - name: runs
          persistentVolumeClaim:
            claimName: wbc-runs
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
---
# Actors reach the learner at wbc-learner:50051 (http://wbc-learner.wbc.svc:50051 from elsewhere in
# the cluster). Only the learner pod is selected; no node port, no load balancer: the gRPC port
# sends the token and the data in clear (no TLS configured here).
apiVersion: v1
kind: Service
metadata:
  name: wbc-learner
  namespace: wbc
  labels:
    app.kubernetes.io/name: wbc
    app.kubernetes.io/part-of: wbc
    app.kubernetes.io/component: learner
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: wbc
    app.kubernetes.io/component: learner
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      # h2c: gRPC over cleartext HTTP/2 (for meshes and gateways that read appProtocol).
      appProtocol: kubernetes.io/h2c
    - name: metrics
      port: 9090
      targetPort: metrics
      protocol: TCP
