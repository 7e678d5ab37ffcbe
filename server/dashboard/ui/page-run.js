// One run's page (#/runs/ID), live over its event stream: the story, the program, the
// scene, the timeline and the world models.
import { h, seconds, statusPill, ACTIVE, errorBox, sourceView } from "./dom.js";
import { api, pictures, pictureUrl, readStream, programs, pollHealth } from "./api.js";
import { every } from "./scope.js";
import { SUMMARY, storyLine, groundTruth } from "./run-words.js";
import { proofTree, rulesInForce } from "./proof.js";

export async function runPage(main, scope, runId) {
  const run = await api("GET", `/runs/${encodeURIComponent(runId)}`);
  const progs = await programs();
  const prog = progs.find((p) => p.id === run.program_id);
  const lines = run.lines; // each instruction's line, as the service read the program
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

  // "find a rule for this": a discovery seeded by this run's program and fault types
  const discover = h("button", { id: "discover", hidden: true, onclick: async () => {
    discover.disabled = true;
    try {
      const d = await api("POST", "/discoveries", { run_id: run.id });
      location.hash = `#/discoveries/${d.id}`;
    } catch (e) { discover.disabled = false; reason.append(errorBox(e)); }
  } }, "Find a rule for this");

  const story = h("ol", { class: "story", id: "story" });
  let after = 0; // the seq of the last event shown
  main.append(
    h("h1", {}, "Run ", h("span", { class: "mono" }, run.id), " ", statusBox, " ", cancel, " ", discover),
    h("p", { id: "run-about" }, `Program ${prog ? prog.name : "(source)"} · robot ${run.robot} · faults ${run.faults.join(" ") || "none"} · seed ${run.seed} · monitor ${run.monitor}`,
      run.final_world && run.final_world.robot_note ? h("span", { class: "muted" }, ` (${run.final_world.robot_note})`) : null),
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
    discover.hidden = !(status === "halted" && run.program_id && run.faults.length);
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
