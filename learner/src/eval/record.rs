//! `episodes.html`: recorded evaluation episodes a person can look at.
//!
//! Why this format: one self-contained HTML file (plain canvas-2D drawing, the data embedded as
//! JSON, nothing loaded from the network) opens in any browser, can be attached to an issue or
//! copied off a headless machine, and can be checked with headless Chromium in tests. A viewer
//! such as Rerun would need its own install on every machine that looks at the result.
//!
//! What is drawn: every model body's collision primitives (boxes, cylinders, capsules, spheres)
//! at the body's simulated pose each recorded step, the links between parent and child bodies,
//! the end effector's frame (thin triad) and the command (thick triad), over a flat ground grid.

use std::collections::BTreeMap;

use nalgebra::Isometry3;
use serde::Serialize;
use sim_core::eval::{self, Controller};
use sim_core::robot::{Robot, Shape};
use sim_core::task::keypoints::pose_error;
use sim_core::task::{CommandRecord, PoseTrackingEnv};

use super::protocol::{eval_sim_config, make_env, AnyController, MassSpec, Plan, Prepared};

/// Control steps between recorded frames (50 Hz control → 25 frames per second).
pub const STRIDE: usize = 2;

fn r4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

fn pose7(p: &Isometry3<f64>) -> [f64; 7] {
    let t = p.translation.vector;
    let q = p.rotation;
    [t.x, t.y, t.z, q.i, q.j, q.k, q.w].map(r4)
}

#[derive(Serialize)]
struct ShapeJson {
    /// `box` (size = half extents), `cylinder` / `capsule` (radius, half length along local
    /// z), `sphere` (radius).
    kind: &'static str,
    size: Vec<f64>,
    /// Pose in the body frame: x, y, z, qx, qy, qz, qw.
    pose: [f64; 7],
}

#[derive(Serialize)]
struct BodyJson {
    name: String,
    /// Parent body index, −1 for the root.
    parent: i64,
    /// `base`, or the joint group of the body's joint (`legs`, `arm`).
    group: String,
    shapes: Vec<ShapeJson>,
}

#[derive(Serialize)]
struct CommandJson {
    id: Option<usize>,
    pos_cm: Option<f64>,
    ori_deg: Option<f64>,
}

#[derive(Default, Serialize)]
struct EpisodeJson {
    controller: String,
    title: String,
    env: usize,
    mass_kg: f64,
    /// Seconds since the start of the recording, per frame.
    t: Vec<f64>,
    /// Per frame: every body's pose, 7 numbers each, bodies in model order.
    poses: Vec<Vec<f64>>,
    target: Vec<[f64; 7]>,
    ee: Vec<[f64; 7]>,
    /// Per frame: position [cm] and orientation [deg] error of the end effector.
    err: Vec<[f64; 2]>,
    /// Per frame: 1 inside a command's scoring window (its last `tracking_window` seconds).
    window: Vec<u8>,
    /// Per frame: which of the episode's commands is running (0, 1, 2, …).
    command: Vec<u32>,
    commands: Vec<CommandJson>,
}

#[derive(Serialize)]
struct PageJson {
    robot: String,
    dt: f64,
    ground: &'static str,
    bodies: Vec<BodyJson>,
    episodes: Vec<EpisodeJson>,
}

fn bodies(robot: &Robot) -> Vec<BodyJson> {
    let m = &robot.model;
    let group_of_joint: BTreeMap<usize, String> = robot
        .joints
        .iter()
        .map(|j| (j.model_joint, j.group.clone()))
        .collect();
    m.bodies
        .iter()
        .map(|b| {
            let (parent, group) = match b.parent_joint {
                Some(j) => (
                    m.joints[j].parent as i64,
                    group_of_joint
                        .get(&j)
                        .cloned()
                        .unwrap_or_else(|| "other".into()),
                ),
                None => (-1, "base".into()),
            };
            BodyJson {
                name: b.name.clone(),
                parent,
                group,
                shapes: b
                    .colliders
                    .iter()
                    .map(|c| {
                        let (kind, size) = match &c.shape {
                            Shape::Box { half_extents: h } => ("box", vec![h.x, h.y, h.z]),
                            Shape::Cylinder {
                                radius,
                                half_length,
                            } => ("cylinder", vec![*radius, *half_length]),
                            Shape::Capsule {
                                radius,
                                half_length,
                            } => ("capsule", vec![*radius, *half_length]),
                            Shape::Sphere { radius } => ("sphere", vec![*radius]),
                        };
                        ShapeJson {
                            kind,
                            size: size.into_iter().map(r4).collect(),
                            pose: pose7(&c.pose),
                        }
                    })
                    .collect(),
            }
        })
        .collect()
}

/// Wraps a controller and records every env's bodies every `STRIDE` control steps.
struct Recorder<'a> {
    inner: &'a mut AnyController,
    step: usize,
    tracks: Vec<EpisodeJson>,
    window_from: usize,
}

impl Controller for Recorder<'_> {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        if self.step.is_multiple_of(STRIDE) {
            let t = self.step as f64 * env.control_dt();
            let nb = env.shared.robot.model.bodies.len();
            for (i, tr) in self.tracks.iter_mut().enumerate() {
                let sim = env.sim(i);
                let mut poses = Vec::with_capacity(nb * 7);
                for b in 0..nb {
                    poses.extend(pose7(&sim.body_pose(b)));
                }
                let ee = sim.state().ee_pose;
                let target = env.target(i);
                let (p, o) = pose_error(&ee, &target);
                let cs = env.command_step(i);
                tr.t.push(r4(t));
                tr.poses.push(poses);
                tr.target.push(pose7(&target));
                tr.ee.push(pose7(&ee));
                tr.err.push([r4(p * 100.0), r4(o.to_degrees())]);
                tr.window.push(u8::from(cs >= self.window_from));
                tr.command.push(0);
            }
        }
        self.step += 1;
        self.inner.act(env, actions);
    }
}

/// Runs `n` envs for one episode each (three commands from the front of the first set-up's
/// command set) with each controller on flat ground at the first payload, and writes the page.
pub fn record(
    plan: &Plan,
    flat: &Prepared,
    n: usize,
    path: &std::path::Path,
) -> Result<usize, String> {
    let mass: MassSpec = plan.masses[0];
    let config = eval_sim_config(plan.base, &flat.setup, mass);
    let per_episode = (config.task.episode_length / config.task.command_period).round() as usize;
    let n = n
        .max(1)
        .min(flat.commands.len() / per_episode.max(1))
        .max(1);
    let commands: Vec<Isometry3<f64>> = flat
        .commands
        .iter()
        .take(n * per_episode)
        .copied()
        .collect();
    let mut episodes = Vec::new();
    for &kind in &plan.controllers {
        let mut env = make_env(&config, &flat.assets, &flat.setup, kind, n, plan.seed)?;
        let mut c = AnyController::new(kind, plan.policy, plan.arm_driver, &env)?;
        let dt = env.control_dt();
        let cmd_steps = (config.task.command_period / dt).round() as usize;
        let win_steps = (config.task.tracking_window / dt).round() as usize;
        let mut rec = Recorder {
            inner: &mut c,
            step: 0,
            tracks: (0..n)
                .map(|i| EpisodeJson {
                    controller: kind.name().into(),
                    title: kind.title().into(),
                    env: i,
                    ..Default::default()
                })
                .collect(),
            // `command_step` counts from 0 at the command's start, before the step is taken.
            window_from: cmd_steps.saturating_sub(win_steps),
        };
        let records = eval::run(&mut env, &mut rec, &commands, |_, _| {});
        let mut tracks = rec.tracks;
        attach_records(&mut tracks, &records, n);
        episodes.extend(tracks);
    }
    let page = PageJson {
        robot: flat.assets.robot.config.name.clone(),
        dt: r4(STRIDE as f64 * plan.base.physics.dt * plan.base.physics.decimation as f64),
        ground: "flat",
        bodies: bodies(&flat.assets.robot),
        episodes,
    };
    let json = serde_json::to_string(&page).map_err(|e| e.to_string())?;
    std::fs::write(path, html(&json)).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(n)
}

/// Adds each env's command outcomes, and the running command's index per frame (counted from
/// the changes of the target).
fn attach_records(tracks: &mut [EpisodeJson], records: &[CommandRecord], n: usize) {
    for r in records {
        let Some(id) = r.id else { continue };
        let tr = &mut tracks[id % n];
        if tr.commands.is_empty() {
            tr.mass_kg = r4(r.added_mass);
        }
        tr.commands.push(CommandJson {
            id: Some(id),
            pos_cm: r.errors().map(|e| r4(e.0 * 100.0)),
            ori_deg: r.errors().map(|e| r4(e.1)),
        });
    }
    for tr in tracks.iter_mut() {
        let last = tr.commands.len().saturating_sub(1) as u32;
        let mut k = 0u32;
        for f in 0..tr.target.len() {
            if f > 0 && tr.target[f] != tr.target[f - 1] {
                k += 1;
            }
            tr.command[f] = k.min(last);
        }
    }
}

/// The page: `json` embedded in a `<script type="application/json">` block.
pub fn html(json: &str) -> String {
    // `</` inside the JSON would end the script element.
    let safe = json.replace("</", "<\\/");
    PAGE.replace("/*__DATA__*/", &safe)
}

const PAGE: &str = r##"<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>wbc-eval: recorded episodes</title>
<!-- Generated by wbc-eval. Self-contained: no network access, plain canvas 2D. -->
<style>
  html, body { margin: 0; height: 100%; font-family: sans-serif; background: #f4f4f4; overflow: hidden; }
  #bar { height: 44px; box-sizing: border-box; padding: 6px 10px; background: #222; color: #eee;
         display: flex; gap: 10px; align-items: center; font-size: 14px; }
  #bar select, #bar button { font-size: 14px; }
  #slider { flex: 1; min-width: 150px; }
  #time { font-family: monospace; min-width: 7em; }
  #view { display: block; width: 100vw; height: calc(100vh - 44px); background: #fbfbfb; cursor: grab; }
  #hud { position: absolute; left: 10px; top: 54px; background: rgba(255,255,255,0.88); padding: 6px 10px;
         font: 13px monospace; border-radius: 4px; white-space: pre; pointer-events: none; }
  #help { position: absolute; right: 10px; bottom: 8px; color: #777; font-size: 12px; pointer-events: none; }
</style>
</head>
<body>
<div id="bar">
  <select id="episode" title="episode"></select>
  <button id="play">Pause</button>
  <input id="slider" type="range" min="0" value="0" step="1">
  <span id="time"></span>
  <label>speed <select id="speed">
    <option>0.25</option><option>0.5</option><option selected>1</option><option>2</option><option>4</option>
  </select></label>
  <label><input type="checkbox" id="follow" checked> follow</label>
</div>
<canvas id="view"></canvas>
<div id="hud"></div>
<div id="help">drag: rotate · wheel: zoom · space: play/pause · ←/→: step</div>
<script id="data" type="application/json">/*__DATA__*/</script>
<script>
"use strict";
const D = JSON.parse(document.getElementById("data").textContent);
const canvas = document.getElementById("view");
const ctx = canvas.getContext("2d");
const sel = document.getElementById("episode");
const slider = document.getElementById("slider");
const playBtn = document.getElementById("play");
const speedSel = document.getElementById("speed");
const followBox = document.getElementById("follow");
const hud = document.getElementById("hud");
const timeEl = document.getElementById("time");

// ---- small vector / quaternion helpers (quaternions are [x, y, z, w]) ----
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = (a) => { const n = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / n, a[1] / n, a[2] / n]; };
function qrot(q, v) {
  const u = [q[0], q[1], q[2]], w = q[3];
  const t = scale(cross(u, v), 2);
  return add(add(v, scale(t, w)), cross(u, t));
}
function qmul(a, b) {
  return [
    a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1],
    a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
    a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3],
    a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2],
  ];
}
const poseOf = (a, off) => ({ p: [a[off], a[off + 1], a[off + 2]], q: [a[off + 3], a[off + 4], a[off + 5], a[off + 6]] });
const apply = (pose, v) => add(pose.p, qrot(pose.q, v));
const compose = (a, b) => ({ p: apply(a, b.p), q: qmul(a.q, b.q) });

// ---- meshes of the collision primitives, in each body's frame: lists of polygons ----
function boxFaces(h) {
  const c = [];
  for (const x of [-1, 1]) for (const y of [-1, 1]) for (const z of [-1, 1]) c.push([x * h[0], y * h[1], z * h[2]]);
  const f = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]];
  return f.map((idx) => idx.map((i) => c[i]));
}
function cylFaces(r, hl, n) {
  const top = [], bot = [], faces = [];
  for (let i = 0; i < n; i++) {
    const a = (2 * Math.PI * i) / n;
    top.push([r * Math.cos(a), r * Math.sin(a), hl]);
    bot.push([r * Math.cos(a), r * Math.sin(a), -hl]);
  }
  for (let i = 0; i < n; i++) { const j = (i + 1) % n; faces.push([bot[i], bot[j], top[j], top[i]]); }
  faces.push(top.slice());
  faces.push(bot.slice().reverse());
  return faces;
}
function sphereFaces(r, rings, segs, zoff) {
  const faces = [];
  const pt = (i, j) => {
    const th = (Math.PI * i) / rings, ph = (2 * Math.PI * j) / segs;
    return [r * Math.sin(th) * Math.cos(ph), r * Math.sin(th) * Math.sin(ph), r * Math.cos(th) + zoff];
  };
  for (let i = 0; i < rings; i++) for (let j = 0; j < segs; j++) {
    faces.push([pt(i, j), pt(i + 1, j), pt(i + 1, j + 1), pt(i, j + 1)]);
  }
  return faces;
}
function shapeFaces(s) {
  if (s.kind === "box") return boxFaces(s.size);
  if (s.kind === "cylinder") return cylFaces(s.size[0], s.size[1], 14);
  if (s.kind === "capsule") {
    const [r, hl] = s.size;
    return cylFaces(r, hl, 12)
      .concat(sphereFaces(r, 4, 10, hl).slice(0, 20))
      .concat(sphereFaces(r, 4, 10, -hl).slice(20));
  }
  return sphereFaces(s.size[0], 5, 10, 0);
}
const BODY_MESH = D.bodies.map((b) => {
  const polys = [];
  for (const s of b.shapes) {
    const sp = poseOf(s.pose, 0);
    for (const f of shapeFaces(s)) polys.push(f.map((v) => apply(sp, v)));
  }
  return polys;
});
const GROUP_COLOR = { base: [70, 110, 170], legs: [90, 90, 95], arm: [230, 140, 40], other: [150, 150, 150] };

// ---- episodes ----
D.episodes.forEach((e, i) => {
  const o = document.createElement("option");
  o.value = i;
  o.textContent = `${e.title} · env ${e.env} · ${e.mass_kg.toFixed(2)} kg`;
  sel.appendChild(o);
});
let ep = 0, frame = 0, playing = true, clock = 0;
let cam = { yaw: -2.2, pitch: 0.3, dist: 3.8, center: [0, 0, 0.7] };

function params() {
  const h = new URLSearchParams(location.hash.slice(1));
  if (h.has("episode")) ep = Math.min(D.episodes.length - 1, Math.max(0, parseInt(h.get("episode"), 10) || 0));
  if (h.has("frame")) frame = Math.max(0, parseInt(h.get("frame"), 10) || 0);
  if (h.has("paused")) playing = false;
}

function setEpisode(i) {
  ep = i;
  sel.value = String(i);
  const n = D.episodes[ep].t.length;
  slider.max = String(Math.max(0, n - 1));
  frame = Math.min(frame, n - 1);
  clock = frame * D.dt;
}

// ---- camera and drawing ----
function resize() {
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.round(canvas.clientWidth * dpr);
  canvas.height = Math.round(canvas.clientHeight * dpr);
}
function camera() {
  const c = cam.center, cp = Math.cos(cam.pitch);
  const eye = add(c, scale([cp * Math.cos(cam.yaw), cp * Math.sin(cam.yaw), Math.sin(cam.pitch)], cam.dist));
  const f = norm(sub(c, eye));
  const r = norm(cross(f, [0, 0, 1]));
  const u = cross(r, f);
  const F = canvas.height / 2 / Math.tan((45 * Math.PI) / 180 / 2);
  return { eye, f, r, u, F, W: canvas.width, H: canvas.height };
}
function project(C, p) {
  const d = sub(p, C.eye);
  const z = dot(d, C.f);
  if (z < 0.05) return null;
  return [C.W / 2 + (C.F * dot(d, C.r)) / z, C.H / 2 - (C.F * dot(d, C.u)) / z, z];
}
function line(C, a, b, color, width) {
  const pa = project(C, a), pb = project(C, b);
  if (!pa || !pb) return;
  ctx.strokeStyle = color;
  ctx.lineWidth = width;
  ctx.beginPath();
  ctx.moveTo(pa[0], pa[1]);
  ctx.lineTo(pb[0], pb[1]);
  ctx.stroke();
}
function triad(C, pose, len, width, alpha) {
  const cols = [`rgba(220,30,30,${alpha})`, `rgba(30,170,30,${alpha})`, `rgba(30,60,220,${alpha})`];
  [[1, 0, 0], [0, 1, 0], [0, 0, 1]].forEach((a, k) => line(C, pose.p, apply(pose, scale(a, len)), cols[k], width));
}
const LIGHT = norm([0.4, 0.3, 1.0]);

function draw() {
  const E = D.episodes[ep];
  const k = Math.min(frame, E.t.length - 1);
  const poses = E.poses[k];
  const base = poseOf(poses, 0);
  if (followBox.checked) cam.center = [base.p[0], base.p[1], base.p[2] + 0.25];
  const C = camera();
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.fillStyle = "#fbfbfb";
  ctx.fillRect(0, 0, C.W, C.H);
  // Ground grid (flat, z = 0), 0.5 m spacing around the view centre.
  const gx = Math.round(cam.center[0] * 2) / 2, gy = Math.round(cam.center[1] * 2) / 2;
  for (let i = -8; i <= 8; i++) {
    const w = i % 2 === 0 ? 1.2 : 0.6;
    line(C, [gx + i * 0.5, gy - 4, 0], [gx + i * 0.5, gy + 4, 0], "#cfcfcf", w);
    line(C, [gx - 4, gy + i * 0.5, 0], [gx + 4, gy + i * 0.5, 0], "#cfcfcf", w);
  }
  // Robot: every primitive's faces, painter-sorted, Lambert-shaded.
  const polys = [];
  D.bodies.forEach((b, bi) => {
    const bp = poseOf(poses, bi * 7);
    const col = GROUP_COLOR[b.group] || GROUP_COLOR.other;
    for (const f of BODY_MESH[bi]) {
      const w = f.map((v) => apply(bp, v));
      const n = norm(cross(sub(w[1], w[0]), sub(w[2], w[0])));
      const pr = w.map((v) => project(C, v));
      if (pr.some((p) => !p)) continue;
      const depth = pr.reduce((s, p) => s + p[2], 0) / pr.length;
      const shade = 0.45 + 0.55 * Math.abs(dot(n, LIGHT));
      polys.push({ pr, depth, c: col.map((x) => Math.round(x * shade)) });
    }
  });
  polys.sort((a, b) => b.depth - a.depth);
  for (const p of polys) {
    ctx.fillStyle = `rgb(${p.c[0]},${p.c[1]},${p.c[2]})`;
    ctx.strokeStyle = "rgba(0,0,0,0.18)";
    ctx.lineWidth = 0.6;
    ctx.beginPath();
    ctx.moveTo(p.pr[0][0], p.pr[0][1]);
    for (let i = 1; i < p.pr.length; i++) ctx.lineTo(p.pr[i][0], p.pr[i][1]);
    ctx.closePath();
    ctx.fill();
    ctx.stroke();
  }
  // Kinematic tree: parent body origin → child body origin.
  D.bodies.forEach((b, bi) => {
    if (b.parent < 0) return;
    line(C, poseOf(poses, b.parent * 7).p, poseOf(poses, bi * 7).p, "rgba(20,20,20,0.55)", 1.5);
  });
  // End effector (thin) and command (thick) frames, and the gap between them.
  const ee = poseOf(E.ee[k], 0), tg = poseOf(E.target[k], 0);
  ctx.setLineDash([6, 4]);
  line(C, ee.p, tg.p, "rgba(200,0,150,0.8)", 1.5);
  ctx.setLineDash([]);
  triad(C, tg, 0.18, 4, 0.55);
  triad(C, ee, 0.12, 2, 1.0);
  const pt = project(C, tg.p);
  if (pt) {
    ctx.fillStyle = "rgba(200,0,150,0.9)";
    ctx.beginPath();
    ctx.arc(pt[0], pt[1], 4 * (window.devicePixelRatio || 1), 0, 2 * Math.PI);
    ctx.fill();
  }
  // Text.
  const ci = E.command[k];
  const cmd = E.commands[ci];
  const res = (c) => !c ? "running" : c.pos_cm === null ? "FAILED (episode ended)" : `${c.pos_cm.toFixed(2)} cm / ${c.ori_deg.toFixed(2)}°`;
  const lines = [
    `${D.robot} · ${E.title} · env ${E.env} · payload ${E.mass_kg.toFixed(2)} kg`,
    `t = ${E.t[k].toFixed(2)} s   command ${ci + 1}${E.window[k] ? "  [scoring window]" : ""}`,
    `error now: ${E.err[k][0].toFixed(2)} cm / ${E.err[k][1].toFixed(2)}°`,
    ...E.commands.map((c, i) => `command ${i + 1} (#${c.id}): ${res(c)}`),
  ];
  hud.textContent = lines.join("\n");
  timeEl.textContent = `${E.t[k].toFixed(2)} s`;
  slider.value = String(k);
}

// ---- interaction ----
let drag = null;
canvas.addEventListener("mousedown", (e) => { drag = [e.clientX, e.clientY]; canvas.style.cursor = "grabbing"; });
window.addEventListener("mouseup", () => { drag = null; canvas.style.cursor = "grab"; });
window.addEventListener("mousemove", (e) => {
  if (!drag) return;
  cam.yaw -= (e.clientX - drag[0]) * 0.008;
  cam.pitch = Math.max(-0.2, Math.min(1.5, cam.pitch + (e.clientY - drag[1]) * 0.008));
  drag = [e.clientX, e.clientY];
  draw();
});
canvas.addEventListener("wheel", (e) => {
  e.preventDefault();
  cam.dist = Math.max(0.5, Math.min(15, cam.dist * Math.exp(e.deltaY * 0.001)));
  draw();
}, { passive: false });
sel.addEventListener("change", () => { setEpisode(parseInt(sel.value, 10)); draw(); });
slider.addEventListener("input", () => { frame = parseInt(slider.value, 10); clock = frame * D.dt; draw(); });
playBtn.addEventListener("click", () => { playing = !playing; playBtn.textContent = playing ? "Pause" : "Play"; });
window.addEventListener("keydown", (e) => {
  if (e.key === " ") { playBtn.click(); e.preventDefault(); }
  if (e.key === "ArrowRight" || e.key === "ArrowLeft") {
    const n = D.episodes[ep].t.length;
    frame = Math.max(0, Math.min(n - 1, frame + (e.key === "ArrowRight" ? 1 : -1)));
    clock = frame * D.dt;
    draw();
  }
});
window.addEventListener("resize", () => { resize(); draw(); });

let last = null;
function tick(now) {
  if (last !== null && playing) {
    const n = D.episodes[ep].t.length;
    clock += ((now - last) / 1000) * parseFloat(speedSel.value);
    if (clock > (n - 1) * D.dt) clock = 0;
    frame = Math.floor(clock / D.dt);
    draw();
  }
  last = now;
  requestAnimationFrame(tick);
}

params();
setEpisode(ep);
playBtn.textContent = playing ? "Pause" : "Play";
resize();
draw();
requestAnimationFrame(tick);
</script>
</body>
</html>
"##;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn page_embeds_the_data_safely() {
        let h = html(r#"{"a":"</script>"}"#);
        assert!(h.contains(r#"{"a":"<\/script>"}"#));
        assert_eq!(h.matches("</script>").count(), 2);
        assert!(
            !h.contains("http://") && !h.contains("https://"),
            "no network loads"
        );
    }
}
