#!/usr/bin/env python3
"""Consistency checks of the wbc Kubernetes manifests that a schema cannot express.

    check_manifests.py check FILE...          every document of the rendered manifests (plus the
                                              example Secret, which is created out of band)
    check_manifests.py args FILE DEPLOYMENT   the first container's args of a Deployment, one per
                                              line (validate.sh runs them in docker)
    check_manifests.py data FILE NAME KEY     a ConfigMap's data[KEY]

What `check` verifies, with the reason:
  * every document has apiVersion, kind, metadata.name, and the one namespace of the cluster;
  * no two objects share kind/namespace/name;
  * Deployments: spec.selector.matchLabels is a subset of the pod template's labels (else the
    API server rejects the Deployment); the learner is 1 replica with the Recreate strategy;
    every container sets image, resource requests and limits (cpu and memory), and limits are
    not below requests; every volumeMount names a volume of the pod; every probe's port is a
    container port (by name or number);
  * every ConfigMap, Secret and PersistentVolumeClaim that a pod volume references exists;
  * every Service selects at least one Deployment's pods, and each Service targetPort is a port
    of every container it selects;
  * a container's `--config` path and `--token file:` path lie under one of its volume mounts,
    and the config file name is a key of the mounted ConfigMap;
  * the actors' `--learner` URL names a Service and one of its ports.
"""

import sys
from urllib.parse import urlparse

import yaml

errors = []


def err(msg):
    errors.append(msg)


def load(paths):
    docs = []
    for p in paths:
        with open(p, encoding="utf-8") as f:
            for d in yaml.safe_load_all(f):
                if d is not None:
                    docs.append((p, d))
    return docs


def key(d):
    m = d.get("metadata", {})
    return (d.get("kind"), m.get("namespace"), m.get("name"))


def q(v):
    """Kubernetes quantity -> float (cpu in cores, memory in bytes)."""
    s = str(v)
    units = {"m": 1e-3, "k": 1e3, "M": 1e6, "G": 1e9, "T": 1e12,
             "Ki": 2**10, "Mi": 2**20, "Gi": 2**30, "Ti": 2**40}
    for u in sorted(units, key=len, reverse=True):
        if s.endswith(u):
            return float(s[: -len(u)]) * units[u]
    return float(s)


def container_ports(c):
    names, numbers = set(), set()
    for p in c.get("ports", []) or []:
        numbers.add(p["containerPort"])
        if "name" in p:
            names.add(p["name"])
    return names, numbers


def port_ok(port, c):
    names, numbers = container_ports(c)
    return port in names if isinstance(port, str) else port in numbers


def arg_after(args, flag):
    for i, a in enumerate(args):
        if a == flag and i + 1 < len(args):
            return args[i + 1]
        if a.startswith(flag + "="):
            return a.split("=", 1)[1]
    return None


def check(paths):
    docs = load(paths)
    objs = {}
    for path, d in docs:
        where = f"{path}: {d.get('kind')}/{d.get('metadata', {}).get('name')}"
        for field in ("apiVersion", "kind"):
            if not d.get(field):
                err(f"{where}: no {field}")
        if not d.get("metadata", {}).get("name"):
            err(f"{where}: no metadata.name")
        if key(d) in objs:
            err(f"{where}: duplicate of an object in {objs[key(d)][0]}")
        objs[key(d)] = (path, d)

    namespaces = {d["metadata"]["name"] for _, d in objs.values() if d.get("kind") == "Namespace"}
    if len(namespaces) != 1:
        err(f"expected exactly one Namespace, found {sorted(namespaces)}")
    ns = next(iter(namespaces), None)
    for (kind, namespace, name), (path, _) in objs.items():
        if kind != "Namespace" and namespace != ns:
            err(f"{path}: {kind}/{name} is in namespace {namespace!r}, not {ns!r}")

    def exists(kind, name):
        return (kind, ns, name) in objs

    deployments = [d for _, d in objs.values() if d.get("kind") == "Deployment"]
    services = [d for _, d in objs.values() if d.get("kind") == "Service"]
    for dep in deployments:
        name = dep["metadata"]["name"]
        spec = dep["spec"]
        tpl = spec["template"]
        labels = tpl.get("metadata", {}).get("labels", {}) or {}
        sel = spec.get("selector", {}).get("matchLabels", {}) or {}
        if not sel:
            err(f"Deployment/{name}: empty selector")
        for k, v in sel.items():
            if labels.get(k) != v:
                err(f"Deployment/{name}: selector {k}={v} does not match the pod template's labels")
        pod = tpl["spec"]
        volumes = {v["name"]: v for v in pod.get("volumes", []) or []}
        for v in volumes.values():
            if "configMap" in v and not exists("ConfigMap", v["configMap"]["name"]):
                err(f"Deployment/{name}: volume {v['name']} needs ConfigMap {v['configMap']['name']}, which is not defined")
            if "secret" in v and not exists("Secret", v["secret"]["secretName"]):
                err(f"Deployment/{name}: volume {v['name']} needs Secret {v['secret']['secretName']}, which is not defined")
            if "persistentVolumeClaim" in v and not exists("PersistentVolumeClaim", v["persistentVolumeClaim"]["claimName"]):
                err(f"Deployment/{name}: volume {v['name']} needs PVC {v['persistentVolumeClaim']['claimName']}, which is not defined")
        for c in pod.get("containers", []):
            cn = f"Deployment/{name} container {c.get('name')}"
            if not c.get("image"):
                err(f"{cn}: no image")
            res = c.get("resources", {}) or {}
            for part in ("requests", "limits"):
                for r in ("cpu", "memory"):
                    if r not in (res.get(part) or {}):
                        err(f"{cn}: no resources.{part}.{r}")
            for r in ("cpu", "memory"):
                try:
                    if q(res["limits"][r]) < q(res["requests"][r]):
                        err(f"{cn}: {r} limit below its request")
                except (KeyError, TypeError, ValueError):
                    pass
            mounts = c.get("volumeMounts", []) or []
            for m in mounts:
                if m["name"] not in volumes:
                    err(f"{cn}: volumeMount {m['name']} has no volume")
            for probe in ("livenessProbe", "readinessProbe", "startupProbe"):
                p = c.get(probe)
                if p and "tcpSocket" in p and not port_ok(p["tcpSocket"]["port"], c):
                    err(f"{cn}: {probe} port {p['tcpSocket']['port']} is not a container port")
            args = (c.get("command") or []) + (c.get("args") or [])

            def mount_for(path):
                best = None
                for m in mounts:
                    mp = m["mountPath"].rstrip("/") + "/"
                    if path.startswith(mp) and (best is None or len(mp) > len(best[0])):
                        best = (mp, m)
                return best

            cfg = arg_after(args, "--config")
            if cfg:
                hit = mount_for(cfg)
                if not hit:
                    err(f"{cn}: --config {cfg} is not under a volume mount")
                else:
                    vol = volumes.get(hit[1]["name"], {})
                    if "configMap" in vol:
                        cm = objs.get(("ConfigMap", ns, vol["configMap"]["name"]))
                        fname = cfg[len(hit[0]):]
                        if cm and fname not in (cm[1].get("data") or {}):
                            err(f"{cn}: --config {cfg}: ConfigMap {vol['configMap']['name']} has no key {fname}")
            tok = arg_after(args, "--token")
            if tok is None:
                err(f"{cn}: no --token (a non-loopback learner requires one)")
            elif tok.startswith("file:"):
                hit = mount_for(tok[5:])
                if not hit:
                    err(f"{cn}: --token {tok} is not under a volume mount")
                else:
                    vol = volumes.get(hit[1]["name"], {})
                    sec = objs.get(("Secret", ns, (vol.get("secret") or {}).get("secretName")))
                    fname = tok[5:][len(hit[0]):]
                    if sec is None:
                        err(f"{cn}: --token {tok} is not on a Secret volume")
                    elif fname not in {**(sec[1].get("data") or {}), **(sec[1].get("stringData") or {})}:
                        err(f"{cn}: --token {tok}: Secret has no key {fname}")
            learner = arg_after(args, "--learner")
            if learner:
                u = urlparse(learner)
                host = u.hostname.split(".")[0] if u.hostname else None
                svc = objs.get(("Service", ns, host))
                if not svc:
                    err(f"{cn}: --learner {learner}: no Service {host}")
                elif u.port not in {p["port"] for p in svc[1]["spec"]["ports"]}:
                    err(f"{cn}: --learner {learner}: Service {host} has no port {u.port}")
        if name == "wbc-learner":
            if spec.get("replicas") != 1:
                err("Deployment/wbc-learner: must have 1 replica")
            if spec.get("strategy", {}).get("type") != "Recreate":
                err("Deployment/wbc-learner: strategy must be Recreate (never two learners)")

    for svc in services:
        sname = svc["metadata"]["name"]
        sel = svc["spec"].get("selector") or {}
        selected = [d for d in deployments
                    if all((d["spec"]["template"]["metadata"].get("labels") or {}).get(k) == v for k, v in sel.items())]
        if not sel or not selected:
            err(f"Service/{sname}: selects no Deployment's pods")
        for p in svc["spec"]["ports"]:
            target = p.get("targetPort", p["port"])
            for d in selected:
                for c in d["spec"]["template"]["spec"]["containers"]:
                    if not port_ok(target, c):
                        err(f"Service/{sname} port {p.get('name', p['port'])}: targetPort {target} is not a port of "
                            f"Deployment/{d['metadata']['name']} container {c['name']}")

    counts = {}
    for (kind, _, _) in objs:
        counts[kind] = counts.get(kind, 0) + 1
    return counts


def main(argv):
    if len(argv) >= 2 and argv[1] == "check":
        counts = check(argv[2:])
        if errors:
            for e in errors:
                print(f"  - {e}", file=sys.stderr)
            return 1
        print("  " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())))
        return 0
    if len(argv) == 4 and argv[1] == "args":
        for _, d in load([argv[2]]):
            if d.get("kind") == "Deployment" and d["metadata"]["name"] == argv[3]:
                print("\n".join(d["spec"]["template"]["spec"]["containers"][0]["args"]))
                return 0
        print(f"no Deployment {argv[3]}", file=sys.stderr)
        return 1
    if len(argv) == 5 and argv[1] == "data":
        for _, d in load([argv[2]]):
            if d.get("kind") == "ConfigMap" and d["metadata"]["name"] == argv[3]:
                sys.stdout.write(d["data"][argv[4]])
                return 0
        print(f"no ConfigMap {argv[3]}", file=sys.stderr)
        return 1
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
