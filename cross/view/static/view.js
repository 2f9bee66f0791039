"use strict";
// The page: one WebSocket to the view, which sends a hello (mode, pitch, cameras and, in a
// replay, the recording) and then state frames; everything is drawn on the next animation frame.

const page = {hello: null, drawer: null, state: null, pending: false, frames: 0, lastStamp: 0,
  latencies: [], showTruth: true, replay: {index: 0, playing: false, speed: 1, clock: null}};
const MAX_LATENCIES = 5000;
const $ = (id) => document.getElementById(id);
const nowMs = () => performance.timeOrigin + performance.now();

function el(tag, text, cls) {  // text only: message strings never become markup
  const node = document.createElement(tag);
  if (text !== undefined && text !== null) node.textContent = String(text);
  if (cls) node.className = cls;
  return node;
}

function fixed(v, digits) { return typeof v === "number" ? v.toFixed(digits) : "–"; }

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  ws.onopen = () => { $("connection").textContent = "connected"; };
  ws.onclose = () => { $("connection").textContent = "disconnected, retrying"; setTimeout(connect, 1000); };
  ws.onmessage = (event) => {
    const msg = JSON.parse(event.data);
    if (msg.type === "hello") onHello(msg);
    else if (msg.type === "state") { page.state = msg; schedule(); }
  };
}

function schedule() {
  if (!page.pending) { page.pending = true; requestAnimationFrame(render); }
}

function onHello(hello) {
  page.hello = hello;
  page.drawer = new FieldDrawer($("field"), hello.field);
  if (hello.mode === "replay") startReplay(hello.recording);
  schedule();
}

function render() {
  page.pending = false;
  if (!page.hello) return;
  if (page.hello.mode === "replay") { renderReplay(); return; }
  if (!page.state) return;
  drawFrame(page.state.truth, page.state.robots || []);
  const truth = page.state.truth;
  if (truth && truth.stamp_ns !== page.lastStamp) {  // per new truth: stamp to drawn, same machine's clock
    page.lastStamp = truth.stamp_ns;
    page.latencies.push(nowMs() - truth.stamp_ns / 1e6);
    if (page.latencies.length > MAX_LATENCIES) page.latencies.shift();
  }
  showReferee(page.state.referee);
  showCases(page.state.robots || []);
  showProcesses(page.state.status || [], page.state.status_age_s);
  mirror({referee: page.state.referee, status_age_s: page.state.status_age_s, source: page.state.source});
}

function coordinators(robots) {
  // A coordinator is the robot whose own intent names itself.
  const out = {};
  for (const r of robots) if (r.intent && r.intent.coordinator === r.robot) out[r.team] = r.robot;
  return out;
}

function pointOf(target) {
  return target && typeof target === "object" && typeof target.x_m === "number" ? [target.x_m, target.y_m] : null;
}

function targetsOf(r) {
  // The robot's own action target, and a coordinator's assignments to its executors (field points).
  const out = [];
  const own = r.intent && r.intent.action && pointOf(r.intent.action.target);
  if (own) out.push([r.robot, own]);
  for (const a of (r.intent && r.intent.assignments) || []) {
    if (typeof a.target_x_m === "number" && typeof a.target_y_m === "number") out.push([a.robot, [a.target_x_m, a.target_y_m]]);
    for (const act of a.actions || []) { const p = pointOf(act.target); if (p) out.push([a.robot, p]); }
  }
  return out;
}

function drawFrame(truth, robots) {
  const d = page.drawer, camera = page.hello.camera;
  d.begin();
  const where = {};
  for (const r of robots) {
    if (!r.pose) continue;
    where[`${r.team}/${r.robot}`] = [r.pose.x_m, r.pose.y_m];
    const pan = r.percepts ? r.percepts.head_pan_rad : 0;
    d.cone(r.pose, pan, camera);
  }
  if (truth && page.showTruth) {
    for (const t of truth.robots) if (!where[`${t.team}/${t.robot}`]) where[`${t.team}/${t.robot}`] = [t.x_m, t.y_m];
  }
  for (const r of robots) {
    if (!r.pose) continue;
    d.belief(r.team, r.robot, r.pose);
    if (r.percepts && r.percepts.ball) d.believedBall(r.team, r.robot, r.pose, r.percepts.ball);
  }
  for (const r of robots) {
    for (const [robot, to] of targetsOf(r)) {
      const from = where[`${r.team}/${robot}`];
      if (from) d.arrow(r.team, robot, from, to);
    }
  }
  for (const [team, robot] of Object.entries(coordinators(robots))) {
    const at = where[`${team}/${robot}`];
    if (at) d.coordinator(team, robot, at[0], at[1]);
  }
  if (truth && page.showTruth) {
    for (const t of truth.robots) d.trueRobot(t);
    d.trueBall(truth.ball);
  }
  page.frames += 1;
  page.drawnTruth = truth ? {tick: truth.tick, stamp_ns: truth.stamp_ns, sim_time_s: truth.sim_time_s} : null;
}

function quantile(values, q) {
  if (!values.length) return null;
  const sorted = values.slice().sort((a, b) => a - b);
  return sorted[Math.min(sorted.length - 1, Math.ceil(q * sorted.length) - 1)];
}

function latencySummary() {
  const l = page.latencies;
  return {n: l.length, p50_ms: quantile(l, 0.5), p95_ms: quantile(l, 0.95), max_ms: l.length ? Math.max(...l) : null};
}

function mirror(extra) {
  const items = page.drawer.items;
  const drawn = Object.assign({
    mode: page.hello.mode, frames: page.frames, truth_shown: page.showTruth, truth: page.drawnTruth,
    robots: items.filter((i) => i.kind === "truth-robot"), ball: items.find((i) => i.kind === "truth-ball") || null,
    beliefs: items.filter((i) => i.kind === "belief"), belief_balls: items.filter((i) => i.kind === "belief-ball"),
    cones: items.filter((i) => i.kind === "cone"), arrows: items.filter((i) => i.kind === "arrow"),
    coordinators: items.filter((i) => i.kind === "coordinator"), cases: page.cases || [],
    processes: page.processCount || 0, latency: latencySummary(),
  }, extra);
  $("drawn").textContent = JSON.stringify(drawn);
  const lat = drawn.latency;
  const source = drawn.source ? `; read from ${drawn.source === "stream" ? "the view stream" : drawn.source}` : "";
  $("latency").textContent = lat.n ? `truth to screen: p50 ${fixed(lat.p50_ms, 0)} ms, p95 ${fixed(lat.p95_ms, 0)} ms (${lat.n} frames)${source}` : "";
}

function showReferee(ref) {
  const box = $("referee");
  box.replaceChildren();
  if (!ref) { box.textContent = "–"; return; }
  const rows = [["state", ref.state], ["scenario", ref.scenario], ["seed / trial", `${ref.seed} / ${ref.trial}`],
    ["outcome", ref.outcome ? `${ref.outcome} at ${fixed(ref.t_outcome_s, 1)} s` : "–"], ["attacking", ref.attacking_team]];
  box.append(table(null, rows));
}

function table(head, rows) {
  const t = el("table");
  if (head) { const tr = el("tr"); for (const h of head) tr.append(el("th", h)); t.append(tr); }
  for (const row of rows) {
    const tr = el("tr");
    row.forEach((cell, i) => tr.append(el(i === 0 && !head ? "th" : "td", cell)));
    t.append(tr);
  }
  return t;
}

function assignmentText(a) {
  const where = a.target ? a.target : (typeof a.target_x_m === "number" ? `(${fixed(a.target_x_m, 2)}, ${fixed(a.target_y_m, 2)})` : "");
  const acts = (a.actions || []).map((x) => x.action + (x.target ? " " + (pointOf(x.target) ? `(${pointOf(x.target).map((v) => v.toFixed(2)).join(", ")})` : x.target) : ""));
  return `robot ${a.robot} → ${[where, acts.join(", ")].filter(Boolean).join(": ")}`;
}

function showCases(robots) {
  const box = $("cases"), found = [];
  const coord = coordinators(robots);
  for (const r of robots) {
    if (!r.retrieved) continue;
    const rec = r.retrieved.retrieval, age = r.age_s.retrieved;
    found.push({team: r.team, robot: r.robot, case: rec.case, sim: rec.sim, cost: rec.cost, dist: rec.dist,
      robots: rec.robots, runner_up: rec.runner_up, fallback: rec.fallback, reason: rec.reason, adopted: rec.adopted,
      frame: rec.frame, ball: rec.ball, teammates: rec.teammates, opponents: rec.opponents,
      assignments: (r.retrieved.assignments || []).map(assignmentText), age_s: age, coordinator: coord[r.team] === r.robot,
      runner_up_sim: rec.runner_up_sim, runner_up_cost: rec.runner_up_cost, strategy: r.retrieved.strategy});
  }
  found.sort((a, b) => a.age_s - b.age_s);
  page.cases = found;
  box.replaceChildren();
  if (!found.length) { box.textContent = "no case retrieved yet"; return; }
  for (const c of found) {
    const div = el("div", null, `case ${c.team}`);
    const title = el("div");
    title.append(el("b", `${c.team} ${c.robot}${c.coordinator ? " (coordinator)" : ""}: `), el("code", c.case),
      el("span", ` ${c.strategy}, ${fixed(c.age_s, 1)} s ago${c.adopted ? ", adopted" : ""}`, c.age_s > 5 ? "stale" : ""));
    div.append(title);
    if (c.fallback) div.append(el("div", `reactive fallback: ${c.reason || "no case applied"}`, "fallback"));
    div.append(table(null, [
      ["SimQ / CostQ / DistQ", `${fixed(c.sim, 3)} / ${fixed(c.cost, 2)} / ${fixed(c.dist, 2)}`],
      ["robots", (c.robots || []).join(", ") || "–"],
      ["runner-up", c.runner_up ? `${c.runner_up} (${fixed(c.runner_up_sim, 3)} / ${fixed(c.runner_up_cost, 2)})` : "–"],
      ["problem" + (c.frame ? ` (${c.frame})` : ""), `ball ${c.ball || "–"}; mates ${(c.teammates || []).join(" ") || "–"}; opp. ${(c.opponents || []).join(" ") || "–"}`],
    ]));
    for (const a of c.assignments) div.append(el("div", a));
    box.append(div);
  }
}

function showProcesses(statuses, age) {
  const box = $("processes"), rows = [];
  for (const s of statuses) for (const p of s.processes) {
    rows.push([p.name, p.state, String(p.restarts), p.heartbeat_age_s === null ? "–" : fixed(p.heartbeat_age_s, 2), String(p.decode_errors)]);
  }
  page.processCount = rows.length;
  box.replaceChildren();
  if (!rows.length) { box.textContent = age === null ? "no status yet" : "no manager answered"; return; }
  box.append(el("div", `${statuses.map((s) => s.manager).join(", ")}, ${fixed(age, 1)} s ago`, age > 3 ? "stale" : ""));
  box.append(table(["process", "state", "restarts", "heartbeat s", "refused"], rows));
}

// --- replay: the whole recording came with the hello; play, pause and seek happen here ---

function startReplay(recording) {
  $("replay").hidden = false;
  page.recording = recording;
  const seek = $("seek");
  seek.max = String(Math.max(0, recording.truths.length - 1));
  seek.oninput = () => { page.replay.index = Number(seek.value); page.replay.clock = null; schedule(); };
  $("play").onclick = () => {
    page.replay.playing = !page.replay.playing; page.replay.clock = null;
    $("play").textContent = page.replay.playing ? "pause" : "play";
    schedule();
  };
  $("speed").onchange = () => { page.replay.speed = Number($("speed").value); page.replay.clock = null; };
}

function renderReplay() {
  const rec = page.recording, r = page.replay, n = rec.truths.length;
  if (r.playing && n) {
    const now = nowMs();
    if (r.clock === null) r.clock = {at: now, index: r.index};
    r.index = Math.min(n - 1, r.clock.index + Math.floor((now - r.clock.at) / 1000 * r.speed / rec.header.dt_s));
    if (r.index >= n - 1) { r.playing = false; $("play").textContent = "play"; }
    $("seek").value = String(r.index);
  }
  const truth = n ? rec.truths[r.index] : null;
  drawFrame(truth, []);
  const h = rec.header, out = rec.outcome;
  $("replay-time").textContent = truth ? `${fixed(truth.sim_time_s, 2)} s, tick ${truth.tick} (${r.index + 1}/${n})` : "empty";
  const ended = r.index >= n - 1 && out;
  const referee = {state: ended ? "finished" : "playing", scenario: h.scenario, seed: h.seed, trial: h.trial,
    outcome: ended ? out.outcome : "", t_outcome_s: out ? out.t_outcome_s : 0, attacking_team: h.attacking_team};
  showReferee(referee);
  $("cases").textContent = "a recording holds the truth only";
  $("processes").textContent = "–";
  mirror({referee: referee, replay: {index: r.index, count: n, playing: r.playing}});
  if (r.playing) schedule();
}

$("show-truth").onchange = () => { page.showTruth = $("show-truth").checked; schedule(); };
connect();
