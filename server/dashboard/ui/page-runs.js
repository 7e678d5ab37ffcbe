// The runs page (#/runs): start a run, post a program, the latest runs.
import { $, h, when, statusPill, errorBox, linesOf, caret, sourceView } from "./dom.js";
import { api, programs, faultTypes, robots, forgetPrograms } from "./api.js";
import { every } from "./scope.js";

const RUNS_SHOWN = 100; // the runs page lists the latest this many (GET /runs?limit=)

export async function runsPage(main, scope) {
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
      h("tr", {}, ["run", "status", "program", "robot", "faults", "errors", "recoveries", "duration", "started"].map((c) => h("th", {}, c))),
      ...list.slice().reverse().map((r) =>
        h("tr", { class: "link", dataset: { run: r.id }, onclick: () => (location.hash = `#/runs/${r.id}`) },
          h("td", { class: "mono" }, r.id),
          h("td", {}, statusPill(r.status), r.silent_failure ? h("span", { class: "status failed", title: r.silent_failure }, "silent failure") : null),
          h("td", {}, r.program_id ? names[r.program_id] || r.program_id : "(source)"),
          h("td", {}, r.robot),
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
 *  service knows (with their keys and ranges), the cell's robot, seed, monitor, pace. */
async function startRunForm() {
  const [progs, types, arms] = await Promise.all([programs(true), faultTypes(), robots()]);
  const byType = Object.fromEntries(types.map((t) => [t.type, t]));
  const program = h("select", { id: "run-program", required: true },
    progs.length ? progs.map((p) => h("option", { value: p.id }, `${p.name} (${p.id})`)) : h("option", { value: "" }, "post a program first"));
  const faultsBox = h("div", { id: "faults" });
  const out = h("div", { id: "run-result" });
  const seed = h("input", { id: "run-seed", type: "number", min: 0, value: 0, style: "width:6rem" });
  const monitor = h("select", { id: "run-monitor" }, ["full", "pre", "none"].map((m) => h("option", { value: m }, m)));
  const robot = h("select", { id: "run-robot" }, arms.map((r) =>
    h("option", { value: r.name, title: `${r.model}: ${r.gripper} gripper, opens ${r.max_opening * 1000} mm, reach ${r.reach} m` }, r.title)));
  const paced = h("input", { id: "run-paced", type: "checkbox", checked: true });
  const chosen = () => progs.find((p) => p.id === program.value);

  /** Where a fault of this type can strike the chosen program, as the service says:
   *  `K`, instruction K, or `K.P`, part P of one made of others. */
  function instructionOptions(type) {
    const p = chosen();
    const opts = [h("option", { value: "" }, type.default_index ? `default (${type.default_index})` : "choose…")];
    for (const at of p ? p.fault_positions[type.type] : []) {
      const [k, part] = at.split(".");
      const text = p.instructions[Number(k) - 1];
      opts.push(h("option", { value: at }, part ? `${at}: part ${part} of ${text}` : `${at}: ${text}`));
    }
    return opts;
  }

  /** The values a key takes in the chosen program, as the service says ([low, high]). */
  function range(type, key) {
    const p = chosen();
    const spec = byType[type].keys[key];
    return p ? p.fault_ranges[type][key] : [spec.low, spec.high ?? spec.low];
  }

  function addFault() {
    const typeSel = h("select", { class: "fault-type" }, types.map((t) => h("option", { value: t.type }, t.type)));
    const where = h("select", { class: "fault-at" });
    const keys = h("span", { class: "fault-keys" });
    const row = h("div", { class: "row fault" }, typeSel, "during", where, keys,
      h("button", { type: "button", class: "plain", onclick: () => row.remove() }, "remove"));
    const fill = () => {
      const t = byType[typeSel.value];
      where.replaceChildren(...instructionOptions(t));
      keys.replaceChildren(...Object.entries(t.keys).map(([k, spec]) => {
        const [low, high] = range(t.type, k);
        return h("label", { title: `${low} … ${high} ${spec.unit}` }, `${k} `,
          h("input", { name: k, type: "number", step: spec.whole ? 1 : "any", min: low, max: high, placeholder: spec.default, style: "width:5.5rem" }));
      }));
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
      const keys = [...row.querySelectorAll(".fault-keys input")].filter((i) => i.value !== "").map((i) => {
        const spec = t.keys[i.name];
        const [low, high] = range(t.type, i.name);
        const v = Number(i.value);
        if (!Number.isFinite(v) || v < low || v > high || (spec.whole && !Number.isInteger(v)))
          throw new Error(`fault ${n + 1} (${t.type}): ${i.name} must be ${spec.whole ? "a whole number " : ""}from ${low} to ${high} ${spec.unit}`);
        return `${i.name}=${i.value}`;
      });
      return `${t.type}${at ? `@${at}` : ""}${keys.length ? `:${keys.join(",")}` : ""}`;
    });
  }

  async function start(e) {
    e.preventDefault();
    out.replaceChildren();
    try {
      const body = { program_id: program.value, faults: specs(), seed: Number(seed.value || 0), monitor: monitor.value, robot: robot.value };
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
        h("label", { title: "The cell's robot: the program runs on it as written" }, "Robot ", robot),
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
      forgetPrograms();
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
