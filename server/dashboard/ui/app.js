// Reprise dashboard: plain JavaScript, no build step, no library.
//
// Pages (the part of the address after #): runs (start a run, post a program, the runs),
// runs/ID (one run, live over its event stream), rules, campaigns, campaigns/ID.
// Everything the service sends goes into the page as text (textContent), never as HTML.
// With a token (the field at the top, kept in this tab's session storage) every request
// carries it; the event stream and the pictures are read with fetch for that reason
// (EventSource and <img src> cannot send it).
"use strict";

// -- helpers ----------------------------------------------------------------

const $ = (sel, root = document) => root.querySelector(sel);

/** An element: h("td", {class: "x", onclick: f}, "text", child, ...). */
function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k.startsWith("on")) el.addEventListener(k.slice(2), v);
    else if (k === "dataset") Object.assign(el.dataset, v);
    else el.setAttribute(k, v === true ? "" : String(v));
  }
  for (const c of children.flat()) {
    if (c === undefined || c === null || c === false) continue;
    el.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return el;
}

const TOKEN_KEY = "reprise-token";
const token = () => sessionStorage.getItem(TOKEN_KEY) || "";

function headers(extra = {}) {
  const out = { Accept: "application/json", ...extra };
  if (token()) out.Authorization = `Bearer ${token()}`;
  return out;
}

class ApiError extends Error {
  constructor(status, body) {
    const detail = body && body.detail !== undefined ? body.detail : `HTTP ${status}`;
    super(typeof detail === "string" ? detail : JSON.stringify(detail));
    this.status = status;
    this.body = body || {};
  }
}

/** A JSON request to the service; ApiError with the service's detail when it refuses. */
async function api(method, path, body) {
  const init = { method, headers: headers() };
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  const r = await fetch(path, init);
  const type = r.headers.get("content-type") || "";
  const data = type.includes("json") ? await r.json() : null;
  if (!r.ok) {
    if (r.status === 401) showHealth("401: this service needs its token (field above)");
    throw new ApiError(r.status, data);
  }
  return data;
}

const pictures = new Map(); // path -> object URL (a key moment's picture never changes)

/** An object URL for a PNG the service serves (fetched with the token). */
async function pictureUrl(path, keep = true) {
  if (keep && pictures.has(path)) return pictures.get(path);
  const r = await fetch(path, { headers: headers({ Accept: "image/png" }) });
  if (!r.ok) throw new ApiError(r.status, null);
  const url = URL.createObjectURL(await r.blob());
  if (keep) pictures.set(path, url);
  return url;
}

/** Read a Server-Sent Events stream with fetch, calling onEvent with each event's data;
 *  resolves with the last seq seen when the stream ends (the run ended, or it broke). */
async function readStream(path, after, onEvent, signal) {
  const r = await fetch(path, {
    headers: headers({ Accept: "text/event-stream", ...(after ? { "Last-Event-ID": String(after) } : {}) }),
    signal,
  });
  if (!r.ok) throw new ApiError(r.status, await r.json().catch(() => null));
  const reader = r.body.getReader();
  const decoder = new TextDecoder();
  let buffer = "";
  let last = after;
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return last;
    buffer += decoder.decode(value, { stream: true });
    let cut;
    while ((cut = buffer.indexOf("\n\n")) >= 0) {
      const block = buffer.slice(0, cut);
      buffer = buffer.slice(cut + 2);
      const data = block.split("\n").filter((l) => l.startsWith("data: ")).map((l) => l.slice(6)).join("\n");
      if (!data) continue; // a keep-alive
      const event = JSON.parse(data);
      last = event.seq;
      onEvent(event);
    }
  }
}

const plural = (n, word) => `${n} ${word}${n === 1 ? "" : "s"}`;
const seconds = (t) => (t === undefined || t === null ? "" : `${Number(t).toFixed(2)} s`);
const when = (epoch) => (epoch ? new Date(epoch * 1000).toLocaleTimeString() : "");
const statusPill = (s) => h("span", { class: `status ${s}` }, s);
const ACTIVE = ["pending", "running", "recovering"];
const RUNS_SHOWN = 100; // the runs page lists the latest this many (GET /runs?limit=)

function errorBox(err) {
  return h("div", { class: "error", role: "alert" }, err instanceof Error ? err.message : String(err));
}

/** A text's lines, cut where the parser cuts them (Python's str.splitlines), so that line
 *  numbers here are the ones its errors give. */
const LINE_BREAK = /\r\n|[\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029]/;
const linesOf = (text) => {
  const lines = text.split(LINE_BREAK);
  return lines.length > 1 && lines[lines.length - 1] === "" ? lines.slice(0, -1) : lines;
};

/** A caret under column `column` of `line` (its tabs kept, so that it lines up). */
function caret(line, column) {
  return `${[...line.slice(0, Math.max(0, column - 1))].map((c) => (c === "\t" ? "\t" : " ")).join("")}^`;
}

/** A program's text with line numbers; `marks` maps a line to a class, `notes` a line to
 *  messages shown under it (the parser's errors, at their column). */
function sourceView(text, marks = {}, notes = {}) {
  const box = h("div", { class: "source" });
  linesOf(text).forEach((line, i) => {
    const n = i + 1;
    box.append(h("div", { class: marks[n] || "", dataset: { line: n } }, h("span", { class: "n" }, n), h("span", { class: "t" }, line || " ")));
    for (const note of notes[n] || []) box.append(h("div", { class: "problem" }, note));
  });
  return box;
}

/** The line of each instruction of a program, in order: as the parser reads a program,
 *  every line that is not blank, a comment or a declaration is one instruction. */
const DECLARATIONS = new Set(["FRAME", "PART", "FEEDER", "FIXTURE", "LABEL"]);
function instructionLines(source) {
  const lines = [];
  linesOf(source).forEach((raw, i) => {
    const text = raw.split("#")[0].trim();
    if (!text) return;
    const first = text.split(/\s+/)[0]; // declarations are upper case, as the parser reads them
    if (!DECLARATIONS.has(first)) lines.push(i + 1);
  });
  return lines;
}

let cache = { programs: null, faults: null, rules: null };
async function programs(fresh = false) {
  if (fresh || !cache.programs) cache.programs = await api("GET", "/programs");
  return cache.programs;
}
async function faultTypes() {
  if (!cache.faults) cache.faults = await api("GET", "/faults");
  return cache.faults;
}
async function rules(fresh = false) {
  if (fresh || !cache.rules) cache.rules = await api("GET", "/rules");
  return cache.rules;
}

// -- the page's frame ---------------------------------------------------------

/** What the page shown now must stop when it is left (timers, streams): each page gets
 *  a scope of its own, so a page still loading when another is asked for stops too. */
class Scope {
  constructor() { this.alive = true; this.stops = []; }
  onLeave(stop) { if (this.alive) this.stops.push(stop); else stop(); }
  leave() { this.alive = false; for (const stop of this.stops.splice(0)) stop(); }
}
let shown = new Scope();

function showHealth(text) {
  $("#health").textContent = text;
}

async function pollHealth() {
  try {
    const r = await fetch("/health");
    const body = await r.json();
    showHealth(`${body.status} · ${body.active_runs} active · rules v${body.rules_version}`);
  } catch (e) {
    showHealth("the service does not answer");
  }
}

async function route() {
  shown.leave();
  const scope = (shown = new Scope());
  const [page, id] = (location.hash.replace(/^#\/?/, "") || "runs").split("/");
  for (const a of document.querySelectorAll("header nav a[data-page]")) a.classList.toggle("active", a.dataset.page === page);
  const main = h("div"); // drawn apart, shown while its scope is the one shown
  $("#page").replaceChildren(main);
  const pages = { runs: id ? runPage : runsPage, rules: rulesPage, campaigns: id ? campaignPage : campaignsPage };
  try {
    await (pages[page] || runsPage)(main, scope, id && decodeURIComponent(id));
  } catch (e) {
    if (scope.alive) main.append(errorBox(e));
  }
}

function every(ms, fn) {
  let stopped = false;
  let timer = null;
  const tick = async () => {
    if (stopped) return;
    try { await fn(); } catch (e) { /* the next tick tries again */ }
    if (!stopped) timer = setTimeout(tick, ms);
  };
  tick();
  return () => { stopped = true; clearTimeout(timer); };
}

// -- runs -------------------------------------------------------------------------

async function runsPage(main, scope) {
  const runsBox = h("section", {}, h("h2", {}, "Runs ", h("span", { class: "muted" }, `(the latest ${RUNS_SHOWN})`)));
  let startBox = await startRunForm();
  const posted = async () => { // the start form lists the new program
    const fresh = await startRunForm();
    startBox.replaceWith(fresh);
    startBox = fresh;
  };
  main.append(h("h1", {}, "Runs"), h("div", { class: "cols" }, startBox, postProgramForm(posted)), runsBox);
  const table = h("table", { id: "runs" });
  runsBox.append(table);
  const stop = every(1000, async () => {
    const [list, progs] = await Promise.all([api("GET", `/runs?limit=${RUNS_SHOWN}`), programs()]);
    const names = Object.fromEntries(progs.map((p) => [p.id, p.name]));
    table.replaceChildren(
      h("tr", {}, ["run", "status", "program", "faults", "errors", "recoveries", "duration", "started"].map((c) => h("th", {}, c))),
      ...list.slice().reverse().map((r) =>
        h("tr", { class: "link", dataset: { run: r.id }, onclick: () => (location.hash = `#/runs/${r.id}`) },
          h("td", { class: "mono" }, r.id),
          h("td", {}, statusPill(r.status), r.silent_failure ? h("span", { class: "status failed", title: r.silent_failure }, "silent failure") : null),
          h("td", {}, r.program_id ? names[r.program_id] || r.program_id : "(source)"),
          h("td", { class: "mono" }, r.faults.join(" ") || "none"),
          h("td", {}, r.errors),
          h("td", {}, r.recoveries),
          h("td", {}, r.finished && r.started ? `${(r.finished - r.started).toFixed(1)} s` : ""),
          h("td", {}, when(r.started || r.created)))));
    if (!list.length) table.append(h("tr", {}, h("td", { class: "muted" }, "No runs yet: start one above.")));
  });
  scope.onLeave(stop);
}

/** The form that starts a run: a stored program, faults chosen from the types the
 *  service knows (with their keys and ranges), seed, monitor, pace. */
async function startRunForm() {
  const [progs, types] = await Promise.all([programs(true), faultTypes()]);
  const byType = Object.fromEntries(types.map((t) => [t.type, t]));
  const program = h("select", { id: "run-program", required: true },
    progs.length ? progs.map((p) => h("option", { value: p.id }, `${p.name} (${p.id})`)) : h("option", { value: "" }, "post a program first"));
  const faultsBox = h("div", { id: "faults" });
  const out = h("div", { id: "run-result" });
  const seed = h("input", { id: "run-seed", type: "number", min: 0, value: 0, style: "width:6rem" });
  const monitor = h("select", { id: "run-monitor" }, ["full", "pre", "none"].map((m) => h("option", { value: m }, m)));
  const paced = h("input", { id: "run-paced", type: "checkbox", checked: true });
  const chosen = () => progs.find((p) => p.id === program.value);

  function instructionOptions(type) {
    const p = chosen();
    const opts = [h("option", { value: "" }, type.default_index ? `default (${type.default_index})` : "choose…")];
    (p ? p.instructions : []).forEach((text, i) => {
      const kind = /^MOVE\b/i.test(text) ? "move" : /^(OPEN|CLOSE)\s+HAND\b/i.test(text) ? "hand" : "compound";
      if (!type.needs || type.needs === kind || kind === "compound") opts.push(h("option", { value: i + 1, dataset: { kind } }, `${i + 1}: ${text}`));
    });
    return opts;
  }

  function addFault() {
    const typeSel = h("select", { class: "fault-type" }, types.map((t) => h("option", { value: t.type }, t.type)));
    const where = h("select", { class: "fault-at" });
    const part = h("input", { class: "fault-part", type: "number", min: 1, step: 1, placeholder: "part", title: "the part of the instruction (it is made of others): @K.P", style: "width:4.5rem", hidden: true });
    where.addEventListener("change", () => { part.hidden = where.selectedOptions[0]?.dataset.kind !== "compound"; });
    const keys = h("span", { class: "fault-keys" });
    const row = h("div", { class: "row fault" }, typeSel, "during", where, part, keys,
      h("button", { type: "button", class: "plain", onclick: () => row.remove() }, "remove"));
    const fill = () => {
      const t = byType[typeSel.value];
      where.replaceChildren(...instructionOptions(t));
      part.hidden = true;
      keys.replaceChildren(...Object.entries(t.keys).map(([k, spec]) =>
        h("label", { title: `${spec.low} … ${spec.high} ${spec.unit}` }, `${k} `,
          h("input", { name: k, type: "number", step: spec.whole ? 1 : "any", min: spec.low, max: k === "slot" ? undefined : spec.high, placeholder: spec.default, style: "width:5.5rem" }))));
    };
    typeSel.addEventListener("change", fill);
    program.addEventListener("change", fill);
    fill();
    faultsBox.append(row);
  }

  /** The fault specs the rows say, as the command line writes them; Error naming the row. */
  function specs() {
    return [...faultsBox.querySelectorAll(".fault")].map((row, n) => {
      const t = byType[$(".fault-type", row).value];
      const at = $(".fault-at", row).value;
      if (!at && !t.default_index) throw new Error(`fault ${n + 1} (${t.type}): choose the instruction it happens during`);
      const part = $(".fault-part", row);
      const where = at && !part.hidden && part.value !== "" ? `${at}.${part.value}` : at;
      const keys = [...row.querySelectorAll(".fault-keys input")].filter((i) => i.value !== "").map((i) => {
        const spec = t.keys[i.name];
        const v = Number(i.value);
        if (!Number.isFinite(v) || v < spec.low || (i.name !== "slot" && v > spec.high) || (spec.whole && !Number.isInteger(v)))
          throw new Error(`fault ${n + 1} (${t.type}): ${i.name} must be ${spec.whole ? "a whole number " : ""}from ${spec.low} to ${i.name === "slot" ? "the program's slots" : spec.high} ${spec.unit}`);
        return `${i.name}=${i.value}`;
      });
      return `${t.type}${where ? `@${where}` : ""}${keys.length ? `:${keys.join(",")}` : ""}`;
    });
  }

  async function start(e) {
    e.preventDefault();
    out.replaceChildren();
    try {
      const body = { program_id: program.value, faults: specs(), seed: Number(seed.value || 0), monitor: monitor.value };
      if (paced.checked) body.pace = 1;
      const run = await api("POST", "/runs", body);
      location.hash = `#/runs/${run.id}`;
    } catch (err) {
      out.append(errorBox(err));
    }
  }

  return h("section", {},
    h("h2", {}, "Start a run"),
    h("form", { id: "start-run", onsubmit: start, novalidate: true },
      h("div", { class: "row" }, h("label", {}, "Program ", program)),
      faultsBox,
      h("div", { class: "row" }, h("button", { type: "button", class: "plain", id: "add-fault", onclick: addFault }, "add a fault")),
      h("div", { class: "row" },
        h("label", {}, "Seed ", seed),
        h("label", {}, "Monitor ", monitor),
        h("label", { title: "The robot moves at its own speed, so that you can watch it; unchecked, as fast as the machine computes (the outcome is the same)" }, paced, " at the robot's speed")),
      h("div", { class: "row" }, h("button", { type: "submit", id: "start" }, "Start")),
      out));
}

/** The form that posts a program; the parser's errors are shown at their line and column. */
function postProgramForm(posted) {
  const name = h("input", { id: "program-name", placeholder: "name", required: true });
  const text = h("textarea", { id: "program-source", rows: 14, spellcheck: "false", placeholder: "FRAME park AT (0.35, 0.0, 0.40)\n…\nMOVE ARM TO park" });
  const out = h("div", { id: "program-result" });
  async function post(e) {
    e.preventDefault();
    out.replaceChildren();
    try {
      const p = await api("POST", "/programs", { name: name.value || "program", source: text.value });
      out.append(h("p", { class: "ok" }, `Stored as ${p.id}: ${p.instructions.length} instructions.`));
      cache.programs = null;
      await posted();
    } catch (err) {
      out.append(errorBox(err));
      const problems = (err.body && err.body.problems) || [];
      if (problems.length) {
        const marks = {};
        const notes = {};
        for (const p of problems) {
          marks[p.line] = "bad";
          const line = linesOf(text.value)[p.line - 1] || "";
          (notes[p.line] = notes[p.line] || []).push(`${caret(line, p.column)} line ${p.line}, column ${p.column}: ${p.message}`);
        }
        out.append(sourceView(text.value, marks, notes));
      }
    }
  }
  return h("section", {},
    h("h2", {}, "Post a program"),
    h("form", { id: "post-program", onsubmit: post },
      h("div", { class: "row" }, h("label", {}, "Name ", name)),
      text,
      h("div", { class: "row" }, h("button", { type: "submit" }, "Post")),
      out));
}

// -- one run, live ----------------------------------------------------------------

const SUMMARY = {
  instruction_started: (e) => `${e.part ? `part ${e.part} of ` : ""}#${e.instruction} ${e.text}`,
  instruction_finished: (e) => `#${e.instruction}${e.part ? ` part ${e.part}` : ""} done`,
  fault_injected: (e) => `${e.fault}: ${e.effect}`,
  fault_missed: (e) => `${e.fault} did not happen: ${e.reason}`,
  error_detected: (e) => `${e.phase} #${e.instruction}: ${facts(e)}`,
  precondition_failed: (e) => `before #${e.instruction}: ${facts(e)}`,
  recovery_planned: (e) => `rule ${e.rule} to obtain ${e.goal}${e.attempt > 1 ? ` (attempt ${e.attempt})` : ""}`,
  recovery_action: (e) => `step ${e.step}: ${e.text}`,
  recovery_succeeded: (e) => `rule ${e.rule} put it right`,
  recovery_failed: (e) => `rule ${e.rule || ""}: ${e.reason}`,
  resumed: (e) => `at #${e.at} ${e.text}`,
  rule_cut_off: (e) => e.reason,
  halted: (e) => e.reason,
  completed: () => "the program ran to its end",
};
function facts(e) {
  const parts = [];
  if (e.missing && e.missing.length) parts.push(`missing ${e.missing.join(", ")}`);
  if (e.unexpected && e.unexpected.length) parts.push(`unexpected ${e.unexpected.join(", ")}`);
  return parts.join("; ");
}

async function runPage(main, scope, runId) {
  const run = await api("GET", `/runs/${encodeURIComponent(runId)}`);
  const progs = await programs();
  const prog = progs.find((p) => p.id === run.program_id);
  const lines = instructionLines(run.source);
  const state = { run, events: [], moments: new Map(), selected: null, current: null, part: null, parts: [], suspended: null };
  const controller = new AbortController();

  const statusBox = h("span", { id: "run-status" }, statusPill(run.status));
  const reason = h("p", { id: "run-reason", class: "muted" });
  const cancel = h("button", { class: "danger", id: "cancel", onclick: async () => { try { await api("POST", `/runs/${runId}/cancel`); } catch (e) { reason.replaceChildren(errorBox(e)); } } }, "Stop safely");
  const program = h("div", { id: "program" });
  const partsBox = h("ol", { class: "parts" });
  const timeline = h("ol", { class: "timeline", id: "timeline" });
  const sceneImg = h("img", { id: "scene", alt: "the cell" });
  const sceneCaption = h("div", { class: "muted", id: "scene-caption" });
  const strip = h("div", { class: "strip", id: "moments" });
  const liveButton = h("button", { class: "plain", id: "live", title: "back to the live picture", onclick: () => select(null) }, "live");
  const modelsBox = h("div", { class: "models", id: "models" });
  const modelsCaption = h("span", { class: "muted", id: "models-caption" });

  const story = h("ol", { class: "story", id: "story" });
  let after = 0; // the seq of the last event shown
  main.append(
    h("h1", {}, "Run ", h("span", { class: "mono" }, run.id), " ", statusBox, " ", cancel),
    h("p", {}, `Program ${prog ? prog.name : "(source)"} · faults ${run.faults.join(" ") || "none"} · seed ${run.seed} · monitor ${run.monitor}`),
    reason,
    h("section", {}, h("h2", {}, "What happened"), story),
    h("div", { class: "run-grid" },
      h("div", { class: "panel" }, h("h2", {}, "Program"), program, partsBox),
      h("div", { class: "panel scene" }, h("h2", {}, "Scene ", liveButton), sceneImg, sceneCaption, strip),
      h("div", { class: "panel" }, h("h2", {}, "Timeline"), timeline)),
    h("section", {}, h("h2", {}, "World models ", modelsCaption),
      h("p", { class: "legend" },
        h("span", {}, "red: the error: expected, not in CurrentModel"),
        h("span", {}, "yellow: the error: in CurrentModel, not expected"),
        h("span", {}, "grey: differs only while the step under way goes on")),
      modelsBox));

  function drawProgram() {
    const marks = {};
    if (state.current) marks[lines[state.current - 1]] = "current";
    if (state.suspended) marks[lines[state.suspended - 1]] = "suspended"; // while a recovery runs
    program.replaceChildren(sourceView(run.source, marks));
    partsBox.replaceChildren(...state.parts.map((p, i) => h("li", { class: i + 1 === state.part ? "current" : "" }, p)));
    // the line under way in sight, within the program's own box (the page stays put)
    const box = program.querySelector(".source");
    const line = program.querySelector(".current, .suspended");
    if (box && line) {
      const top = line.offsetTop - box.offsetTop;
      if (top < box.scrollTop || top > box.scrollTop + box.clientHeight - line.offsetHeight)
        box.scrollTop = top - box.clientHeight / 2;
    }
  }

  function drawStatus(status, why) {
    statusBox.replaceChildren(statusPill(status));
    cancel.hidden = !ACTIVE.includes(status);
    liveButton.hidden = !ACTIVE.includes(status);
    reason.textContent = why || "";
  }

  function follow(e) {
    if (e.seq <= after) return; // seen already (the stream was taken up again)
    after = e.seq;
    state.events.push(e);
    if (state.events.length === 1 && ACTIVE.includes(state.run.status)) drawStatus("running");
    if (e.type === "instruction_started") {
      if (e.part) state.part = e.part;
      else { state.current = e.instruction; state.part = null; state.parts = e.parts || []; }
      state.suspended = null;
    } else if (e.type === "error_detected" || e.type === "precondition_failed") {
      state.suspended = e.instruction;
      drawStatus("recovering");
    } else if (e.type === "resumed") {
      state.suspended = null;
      state.current = e.at;
      drawStatus("running");
    } else if (e.type === "completed" || e.type === "halted") {
      state.current = null;
      state.suspended = null;
    }
    const item = eventItem(e);
    item.dataset.arrived = String(performance.timeOrigin + performance.now()); // ms since 1970
    timeline.append(item);
    timeline.scrollTop = timeline.scrollHeight;
    const line = storyLine(e, state);
    if (line) story.append(h("li", { class: `ev-${e.type}` }, line));
    drawProgram();
    if (e.moment) addMoment(e);
  }

  function eventItem(e) {
    const summary = (SUMMARY[e.type] || (() => ""))(e);
    const li = h("li", { class: `ev-${e.type}`, dataset: { seq: e.seq, type: e.type } },
      h("span", { class: "t" }, seconds(e.t)), h("span", { class: "kind" }, e.type.replace(/_/g, " ")), summary,
      e.moment ? h("button", { class: "cam", title: "the scene and the models at this moment", onclick: () => select(e.seq) }, "picture") : null);
    if (e.type === "recovery_planned" && e.proof) li.append(h("details", { class: "proof-box" }, h("summary", {}, "proof"), proofTree(e.proof)));
    if (e.rules_in_force !== undefined) li.append(rulesInForce(e.rules_in_force));
    return li;
  }

  function latestMoment() {
    const seqs = [...state.moments.keys()];
    return seqs.length ? state.moments.get(Math.max(...seqs)) : undefined;
  }

  async function addMoment(e) {
    const moment = await api("GET", e.moment);
    state.moments.set(e.seq, moment);
    const img = h("img", { alt: e.type });
    const thumb = h("button", { dataset: { seq: e.seq }, title: `${e.type} at ${seconds(e.t)}`, onclick: () => select(e.seq) }, img, `${e.type.replace(/_/g, " ")}`);
    const later = [...strip.children].find((b) => Number(b.dataset.seq) > e.seq);
    strip.insertBefore(thumb, later || null); // in the order of the events
    img.src = await pictureUrl(e.picture);
    const latest = latestMoment();
    if (state.selected === null && latest === moment) {
      showModels(moment);
      if (!ACTIVE.includes(state.run.status)) showPicture(moment);
    } else if (state.selected === e.seq) showPicture(moment);
  }

  async function select(seq) {
    state.selected = seq;
    for (const b of strip.querySelectorAll("button")) b.classList.toggle("selected", Number(b.dataset.seq) === seq);
    for (const li of timeline.querySelectorAll("li")) li.classList.toggle("selected", Number(li.dataset.seq) === seq);
    if (seq === null) {
      const last = latestMoment();
      if (last) { showModels(last); showPicture(last); }
      return;
    }
    const moment = state.moments.get(seq) || (await api("GET", `/runs/${runId}/moments/${seq}`));
    showModels(moment);
    showPicture(moment);
  }

  async function showPicture(moment) {
    sceneImg.src = await pictureUrl(moment.picture);
    sceneImg.dataset.source = moment.picture;
    sceneCaption.textContent = `${moment.type.replace(/_/g, " ")} at ${seconds(moment.t)}`;
  }

  function showModels(moment) {
    // The error's own facts (what the monitor compared) are marked as the error; the rest
    // of what differs is only what the step under way has not made true yet, or has
    // changed on its way, unless the run has stopped on it.
    const event = state.events.find((x) => x.seq === moment.seq) || {};
    const decided = ["error_detected", "precondition_failed"].includes(event.type);
    const underWay = ["instruction_started", "fault_injected"].includes(event.type) || (event.type === "error_detected" && event.phase === "during");
    const mark = (fact, differs, own, kind) => (!differs.has(fact) ? "" : own.has(fact) || !underWay ? kind : "differs");
    const missing = new Set(moment.differences.missing);
    const unexpected = new Set(moment.differences.unexpected);
    const ownMissing = new Set(decided ? event.missing || [] : []);
    const ownUnexpected = new Set(decided ? event.unexpected || [] : []);
    modelsCaption.textContent = `at ${moment.type.replace(/_/g, " ")}, ${seconds(moment.t)}`;
    modelsBox.dataset.seq = moment.seq;
    const column = (title, which, mark) => h("div", { dataset: { model: which } }, h("h3", {}, title),
      h("ul", {}, moment.models[which].map((f) => h("li", { class: mark(f) }, f))));
    modelsBox.replaceChildren(
      column("InitialModel", "initial", () => ""),
      column("ExpectedModel", "expected", (f) => mark(f, missing, ownMissing, "missing")),
      column("CurrentModel", "current", (f) => mark(f, unexpected, ownUnexpected, "unexpected")));
  }

  drawStatus(run.status, run.reason);
  drawProgram();
  story.append(h("li", { class: "muted" }, `The program has ${lines.length} instructions; ${run.faults.length === 1 ? `the fault ${run.faults[0]} is to strike` : run.faults.length ? `the faults ${run.faults.join(", ")} are to strike` : "no fault is injected"}.`));

  // live pictures while the run goes and this page shows it (reading them is watching)
  let watching = ACTIVE.includes(run.status);
  sceneCaption.textContent = ACTIVE.includes(run.status) ? "waiting for a worker to take the run" : "";
  let replaced = null; // the live picture before the one shown
  const stopScene = every(250, async () => {
    if (!watching || !state.events.length || state.selected !== null || document.hidden) return;
    const url = await pictureUrl(`/runs/${runId}/scene.png`, false);
    if (!watching || state.selected !== null) return URL.revokeObjectURL(url); // it ended meanwhile
    const old = sceneImg.src;
    sceneImg.src = url;
    sceneImg.dataset.source = "live";
    sceneCaption.textContent = "live";
    if (replaced) URL.revokeObjectURL(replaced);
    replaced = old.startsWith("blob:") && ![...pictures.values()].includes(old) ? old : null;
  });
  scope.onLeave(() => { controller.abort(); stopScene(); });

  // the events: all of them from the start, then live until the run ends
  for (;;) {
    try {
      await readStream(`/runs/${encodeURIComponent(runId)}/events`, after, follow, controller.signal);
    } catch (e) {
      if (controller.signal.aborted) return;
      console.error("the event stream broke", e);
      reason.replaceChildren(errorBox(e));
    }
    if (controller.signal.aborted) return;
    const now = await api("GET", `/runs/${runId}`);
    state.run = now;
    drawStatus(now.status, now.reason);
    if (!ACTIVE.includes(now.status)) break;
    await new Promise((r) => setTimeout(r, 1000)); // the stream broke: take it up again
  }
  watching = false;
  state.current = state.suspended = null;
  drawProgram();
  if (state.selected === null) select(null);
  if (state.run.status === "failed" || state.run.status === "interrupted")
    story.append(h("li", { class: "ev-halted" }, `The run ${state.run.status}: ${state.run.reason || "no reason given"}.`));
  pollHealth();
  const doubt = state.run.silent_failure;
  story.append(h("li", { class: `truth${doubt ? " doubt" : ""}`, id: "ground-truth" },
    groundTruth(state.run), doubt ? ` The run says it completed, yet ${doubt}: a silent failure.` : ""));
}

/** One sentence for each thing a person wants told, in the paper's words (none for the
 *  routine events: those are in the timeline). */
function storyLine(e, state) {
  const at = (i) => `instruction ${i}${state.parts.length && state.part ? ` (part ${state.part})` : ""}`;
  switch (e.type) {
    case "fault_injected": return `${seconds(e.t)}: the fault ${e.fault} struck during ${at(e.instruction)}: ${e.effect}.`;
    case "fault_missed": return `The fault ${e.fault} did not happen: ${e.reason}.`;
    case "error_detected": return `${seconds(e.t)}: the monitor found an error ${e.phase} ${at(e.instruction)}: CurrentModel differs from ExpectedModel (${facts(e)}). The program is suspended.`;
    case "precondition_failed": return `${seconds(e.t)}: before instruction ${e.instruction}, its preconditions do not hold (${facts(e)}). The program is suspended.`;
    case "recovery_planned": {
      const known = (e.proof && e.proof.computed) || [];
      const bound = Object.entries(e.bindings || {}).map(([k, v]) => `${k} = ${v}`).join(", ");
      return `${seconds(e.t)}: to obtain ${e.goal}, the recovery rule ${e.rule} applies${bound ? ` with ${bound}` : ""}${known.length ? `, knowing that ${known.join(" and ")}` : ""}: ${plural((e.steps || []).length, "action")} (${(e.steps || []).join("; ")}).`;
    }
    case "recovery_succeeded": return `${seconds(e.t)}: the recovery worked: the world is as the program expects again.`;
    case "recovery_failed": return `${seconds(e.t)}: the recovery did not work: ${e.reason}.`;
    case "resumed": return `${seconds(e.t)}: the program resumed at instruction ${e.at} (${e.text}).`;
    case "rule_cut_off": return `A rule was cut off: ${e.reason}.`;
    case "halted": return `${seconds(e.t)}: the robot stopped safely: ${e.reason}.`;
    case "completed": return `${seconds(e.t)}: the program ran to its end.`;
    default: return null;
  }
}

/** What the simulator says is true at the end (the models are what the monitor believed;
 *  the service says when the one belies the other: silent_failure). */
function groundTruth(run) {
  const w = run.final_world;
  if (!w) return "The simulator's ground truth was not recorded for this run.";
  const placed = Object.entries(w.fixtures || {}).map(([f, parts]) => `${f}: ${parts.length ? parts.join(", ") : "empty"}`).join("; ");
  const elsewhere = Object.entries(w.parts || {}).filter(([, p]) => !p.on_fixture)
    .map(([name, p]) => `${name} ${p.on_floor ? "on the floor" : "at"} (${p.position.map((v) => v.toFixed(2)).join(", ")})`);
  const m = w.meant;
  const meant = w.unjudged ? ` Not judged against what the program means: ${w.unjudged}.` : !m ? "" :
    ` The program means to put parts on ${m.fixtures.length ? m.fixtures.join(", ") : "no fixture"}` +
    ` and to end with the hand ${m.held ? "holding one" : "empty"}.`;
  return `Ground truth (the simulator): on the fixtures ${placed || "none"}; in the hand ${w.held || "nothing"}` +
    `${elsewhere.length ? `; elsewhere ${elsewhere.join(", ")}` : ""}.${meant}`;
}

/** A recovery decision's proof: the goal, the rule (its text, its version), the bindings,
 *  the conditions that held, what was computed, the actions, and nested subgoals. */
function proofTree(node) {
  const body = h("dl", { class: "proof" });
  const item = (title, ...content) => body.append(h("dt", {}, title), h("dd", {}, ...content));
  item("goal", h("code", {}, node.goal));
  const ruleText = h("pre", { class: "rule-text" }, "…");
  item("rule", h("code", {}, node.rule), h("span", { class: "tag" }, `${node.rule_id || ""} · rule set v${node.rules_version}`), ruleText);
  ruleTextOf(node).then((t) => (ruleText.textContent = t), () => (ruleText.textContent = "(its text is not known any more)"));
  const bindings = Object.entries(node.bindings || {});
  if (bindings.length) item("bindings", h("table", {}, bindings.map(([k, v]) => h("tr", {}, h("td", { class: "mono" }, k), h("td", { class: "mono" }, v)))));
  if (node.conditions && node.conditions.length) item("conditions that held", h("ul", {}, node.conditions.map((c) => h("li", { class: "mono" }, c))));
  if (node.computed && node.computed.length) item("knowing that", h("ul", {}, node.computed.map((c) => h("li", { class: "mono" }, c))));
  if (node.steps && node.steps.length) item("actions", h("ol", {}, node.steps.map((s) => h("li", { class: "mono" }, s))));
  for (const sub of node.subgoals || []) item("subgoal", h("details", { open: true }, h("summary", {}, `to obtain ${sub.goal}`), proofTree(sub)));
  return body;
}

async function ruleTextOf(node) {
  const all = await rules();
  const found = all.find((r) => r.clauses.some((c) => c.id === node.rule_id)) || all.find((r) => r.name === node.rule);
  if (found) return found.text;
  const set = await api("GET", `/rules/versions/${node.rules_version}`);
  const then = (set.rules || []).find((r) => r.name === node.rule);
  if (then) return then.text;
  throw new Error("unknown");
}

/** rules_in_force resolved: the added rules in force at that version, with their texts. */
function rulesInForce(version) {
  const box = h("div", {}, "…");
  const d = h("details", { class: "rules-in-force" }, h("summary", {}, `rules in force: version ${version}`), box);
  d.addEventListener("toggle", async () => {
    if (!d.open || box.dataset.loaded) return;
    try {
      const set = await api("GET", `/rules/versions/${version}`);
      const added = set.rules || [];
      box.dataset.loaded = "1";
      box.replaceChildren(
        h("p", { class: "muted" }, `${added.length} added rule${added.length === 1 ? "" : "s"} in force, and the built-in rules (Rules page).`),
        ...added.map((r) => h("div", { class: "rule" }, h("strong", {}, r.name), h("span", { class: "tag" }, r.kind), h("pre", { class: "rule-text" }, r.text))));
    } catch (e) {
      box.replaceChildren(errorBox(e));
    }
  });
  return d;
}

// -- rules ---------------------------------------------------------------------------

async function rulesPage(main, scope) {
  const text = h("textarea", { id: "rule-text", rows: 8, spellcheck: "false", placeholder: "recovery_rule(name,\n    to_obtain [object_held] when [clear_hand]\n    do [ ... ])." });
  const out = h("div", { id: "rule-result" });
  const list = h("div", { id: "rules" });
  async function draw() {
    const all = await rules(true);
    const kinds = [...new Set(all.map((r) => r.kind))].sort();
    list.replaceChildren(...kinds.map((kind) => h("div", { class: "kind-group" }, h("h3", {}, kind.replace(/_/g, " ")),
      ...all.filter((r) => r.kind === kind).map((r) => h("div", { class: "rule", dataset: { rule: r.id, name: r.name, origin: r.origin } },
        h("strong", {}, r.name), h("span", { class: "tag" }, r.origin === "user" ? "added" : "built in"), h("span", { class: "tag mono" }, r.id),
        r.origin === "user" ? h("button", { class: "danger", style: "float:right", onclick: () => remove(r.id) }, "delete") : null,
        r.cut_offs ? h("p", { class: r.cut_offs.suspect ? "cut-off suspect" : "cut-off muted" },
          `Runs were cut off in this rule ${r.cut_offs.runs} time${r.cut_offs.runs === 1 ? "" : "s"}` +
          `${r.cut_offs.suspect ? `, the last ${r.cut_offs.in_a_row} runs it ran in, in a row: it stops every run that uses it` : ""}` +
          ` (last: ${r.cut_offs.last_run}: ${r.cut_offs.last_reason}).`) : null,
        h("pre", { class: "rule-text" }, r.text || ""))))));
  }
  async function remove(id) {
    if (!confirm(`Delete rule ${id}? Runs stop using it at their next decision.`)) return;
    out.replaceChildren();
    try {
      await api("DELETE", `/rules/${id}`);
      await draw();
    } catch (e) { out.append(errorBox(e)); }
  }
  async function add(e) {
    e.preventDefault();
    out.replaceChildren();
    try {
      const r = await api("POST", "/rules", { text: text.value });
      out.append(h("p", { class: "ok" }, `Added ${r.kind} ${r.name} (${r.id}) as rule set version ${r.version}: in force from the next decision of every run.`));
      text.value = "";
      await draw();
    } catch (err) {
      out.append(errorBox(err));
      const at = /^line (\d+), column (\d+): (.*)$/s.exec(err.message);
      if (at) {
        const [line, column] = [Number(at[1]), Number(at[2])];
        const shown = linesOf(text.value)[line - 1] || "";
        out.append(sourceView(text.value, { [line]: "bad" }, { [line]: [`${caret(shown, column)} line ${line}, column ${column}: ${at[3]}`] }));
      }
    }
  }
  main.append(h("h1", {}, "Rules"),
    h("section", {}, h("h2", {}, "Add a rule"), h("p", { class: "muted" }, "Sensor rules, recovery rules, instruction semantics, background knowledge (the vocabulary: GET /rules/vocabulary). Runs use it from their next decision."),
      h("form", { id: "add-rule", onsubmit: add }, text, h("div", { class: "row" }, h("button", { type: "submit" }, "Add")), out)),
    h("section", {}, h("h2", {}, "Rules in force, by kind"), list));
  await draw();
}

// -- campaigns --------------------------------------------------------------------

async function campaignsPage(main, scope) {
  const progs = await programs(true);
  const program = h("select", { id: "campaign-program" }, progs.map((p) => h("option", { value: p.id }, `${p.name} (${p.id})`)));
  const trials = h("input", { id: "campaign-trials", type: "number", min: 1, value: 20, style: "width:6rem" });
  const faults = h("input", { id: "campaign-faults", placeholder: "every type; or e.g. slip, arm_offset:dx=-0.01..0.01", size: 40 });
  const vary = h("select", { id: "campaign-vary" }, h("option", { value: "" }, "the cell as written"), h("option", { value: "cell" }, "vary the cell"));
  const seed = h("input", { id: "campaign-seed", type: "number", min: 0, value: 1, style: "width:6rem" });
  const monitor = h("select", { id: "campaign-monitor" }, ["full", "pre", "none", "all"].map((m) => h("option", { value: m }, m)));
  const out = h("div");
  const table = h("table", { id: "campaigns" });
  async function start(e) {
    e.preventDefault();
    out.replaceChildren();
    try {
      const body = { program_id: program.value, trials: Number(trials.value), faults: faults.value.split(/\s*,\s*(?=[a-z_]+(?:[:@]|$))/).filter(Boolean), seed: Number(seed.value || 0), monitor: monitor.value };
      if (vary.value) body.vary = vary.value;
      const c = await api("POST", "/campaigns", body);
      location.hash = `#/campaigns/${c.id}`;
    } catch (err) { out.append(errorBox(err)); }
  }
  main.append(h("h1", {}, "Campaigns"),
    h("section", {}, h("h2", {}, "Start a campaign"), h("p", { class: "muted" }, "Randomized fault trials, judged by the simulator's ground truth."),
      h("form", { id: "start-campaign", onsubmit: start },
        h("div", { class: "row" }, h("label", {}, "Program ", program), h("label", {}, "Trials ", trials), h("label", {}, "Seed ", seed)),
        h("div", { class: "row" }, h("label", {}, "Faults ", faults), h("label", {}, "Cell ", vary), h("label", {}, "Monitor ", monitor)),
        h("div", { class: "row" }, h("button", { type: "submit" }, "Start")), out)),
    h("section", {}, h("h2", {}, "Campaigns"), table));
  const names = Object.fromEntries(progs.map((p) => [p.id, p.name]));
  scope.onLeave(every(1500, async () => {
    const list = await api("GET", "/campaigns");
    table.replaceChildren(h("tr", {}, ["campaign", "status", "program", "trials", "progress", "started"].map((c) => h("th", {}, c))),
      ...list.slice().reverse().map((c) => h("tr", { class: "link", onclick: () => (location.hash = `#/campaigns/${c.id}`) },
        h("td", { class: "mono" }, c.id), h("td", {}, statusPill(c.status)), h("td", {}, names[c.program_id] || c.program_id),
        h("td", {}, c.request.trials), h("td", {}, progressBar(c)), h("td", {}, when(c.created)))));
  }));
}

function progressBar(c) {
  const p = c.progress;
  if (!p) return c.status === "done" ? "done" : "";
  const share = p.runs ? (100 * p.runs_done) / p.runs : 0;
  return h("div", {}, h("div", { class: "bar", role: "progressbar", "aria-valuenow": Math.round(share) }, h("div", { style: `width:${share}%` })),
    h("span", { class: "muted" }, `${p.runs_done} / ${p.runs} runs · ${Object.entries(p.outcomes).map(([k, v]) => `${k} ${v}`).join(", ")}`));
}

async function campaignPage(main, scope, id) {
  const head = h("div");
  const body = h("div", { id: "report" });
  main.append(h("h1", {}, "Campaign ", h("span", { class: "mono" }, id)), head, body);
  let drawn = false;
  scope.onLeave(every(1000, async () => {
    if (drawn) return;
    const c = await api("GET", `/campaigns/${encodeURIComponent(id)}`);
    const cancel = c.status === "running" ? h("button", { id: "campaign-cancel", class: "danger", onclick: async () => {
      cancel.disabled = true;
      try { await api("POST", `/campaigns/${encodeURIComponent(id)}/cancel`); } catch (e) { head.append(errorBox(e)); }
    } }, "Cancel") : "";
    head.replaceChildren(h("p", {}, statusPill(c.status), " ", c.reason || "", " · ", `${c.request.trials} trials, seed ${c.request.seed}, monitor ${c.request.monitor} `, cancel), c.status === "running" ? progressBar(c) : "");
    if (c.status === "failed" && !(c.report && c.report.trials)) {
      drawn = true;
      body.replaceChildren(h("p", { class: "error" }, "The campaign failed before any trial was judged: nothing to report."));
    } else if (c.report) { drawn = true; await drawReport(body, c); }
  }));
}

function tableOf(rows, columns) {
  return h("table", {}, h("tr", {}, columns.map((c) => h("th", {}, c.replace(/_/g, " ")))),
    rows.map((r) => h("tr", {}, columns.map((c) => h("td", {}, typeof r[c] === "number" && c.includes("rate") ? `${(100 * r[c]).toFixed(1)} %` : Array.isArray(r[c]) ? r[c].join(", ") : r[c] ?? "")))));
}

async function drawReport(box, c) {
  const r = c.report;
  const counts = Object.entries(r.outcomes || {}).map(([k, v]) => `${k} ${v}`).join(" · ");
  const plots = h("div", { class: "cols plots" });
  box.replaceChildren(
    h("section", {}, h("h2", {}, "Outcome"), h("p", {}, `${r.trials} trials, ${r.runs} runs: success ${(100 * r.success_rate).toFixed(1)} % · ${counts}`),
      r.silent_failures && r.silent_failures.length ? h("p", { class: "error" }, `${r.silent_failures.length} silent failures: the run said completed, the part is not where it should be`) : h("p", { class: "ok" }, "No silent failure.")),
    h("section", {}, h("h2", {}, "Plots"), plots),
    h("section", {}, h("h2", {}, "By fault"), tableOf(r.by_fault || [], ["fault_type", "trials", "placed", "halted", "failed", "silent", "detected", "success_rate"])),
    h("section", {}, h("h2", {}, "By instruction"), tableOf(r.by_instruction || [], ["instruction", "trials", "placed", "halted", "failed", "silent", "detected", "success_rate"])),
    h("section", {}, h("h2", {}, "Safe stops"), tableOf(r.safe_stops || [], ["reason", "count", "outcome"])),
    h("section", {}, h("h2", {}, "Silent failures"), tableOf(r.silent_failures || [], ["trial", "monitor", "faults", "reason"])));
  for (const name of ["success_by_fault", "detection_latency"]) {
    try {
      plots.append(h("img", { alt: name, src: await pictureUrl(`/campaigns/${c.id}/plots/${name}.png`) }));
    } catch (e) { plots.append(h("p", { class: "muted" }, `${name}: ${e.message}`)); }
  }
}

// -- start --------------------------------------------------------------------------

document.addEventListener("DOMContentLoaded", () => {
  const input = $("#token");
  input.value = token();
  input.addEventListener("change", () => {
    if (input.value) sessionStorage.setItem(TOKEN_KEY, input.value);
    else sessionStorage.removeItem(TOKEN_KEY);
    cache = { programs: null, faults: null, rules: null };
    pollHealth();
    if ($("#page [role=alert]")) route(); // it was refused: ask again, with the token
  });
  $("#token-form").addEventListener("submit", (e) => e.preventDefault());
  window.addEventListener("hashchange", route);
  every(5000, pollHealth);
  route();
});
