// The campaigns page (#/campaigns: start one, the campaigns) and one campaign's page
// (#/campaigns/ID: its progress, then its report and plots).
import { h, when, statusPill, errorBox } from "./dom.js";
import { api, pictureUrl, programs, robots } from "./api.js";
import { every } from "./scope.js";

export async function campaignsPage(main, scope) {
  const [progs, arms] = await Promise.all([programs(true), robots()]);
  const program = h("select", { id: "campaign-program" }, progs.map((p) => h("option", { value: p.id }, `${p.name} (${p.id})`)));
  const trials = h("input", { id: "campaign-trials", type: "number", min: 1, value: 20, style: "width:6rem" });
  const faults = h("input", { id: "campaign-faults", placeholder: "every type; or e.g. slip, arm_offset:dx=-0.01..0.01", size: 40 });
  const vary = h("select", { id: "campaign-vary" }, h("option", { value: "" }, "the cell as written"), h("option", { value: "cell" }, "vary the cell"));
  const seed = h("input", { id: "campaign-seed", type: "number", min: 0, value: 1, style: "width:6rem" });
  const monitor = h("select", { id: "campaign-monitor" }, ["full", "pre", "none", "all"].map((m) => h("option", { value: m }, m)));
  const robot = h("select", { id: "campaign-robot" }, arms.map((r) => h("option", { value: r.name }, r.title)));
  const out = h("div");
  const table = h("table", { id: "campaigns" });
  async function start(e) {
    e.preventDefault();
    out.replaceChildren();
    try {
      const body = { program_id: program.value, trials: Number(trials.value), faults: faults.value.split(/\s*,\s*(?=[a-z_]+(?:[:@]|$))/).filter(Boolean), seed: Number(seed.value || 0), monitor: monitor.value, robot: robot.value };
      if (vary.value) body.vary = vary.value;
      const c = await api("POST", "/campaigns", body);
      location.hash = `#/campaigns/${c.id}`;
    } catch (err) { out.append(errorBox(err)); }
  }
  main.append(h("h1", {}, "Campaigns"),
    h("section", {}, h("h2", {}, "Start a campaign"), h("p", { class: "muted" }, "Randomized fault trials, judged by the simulator's ground truth."),
      h("form", { id: "start-campaign", onsubmit: start },
        h("div", { class: "row" }, h("label", {}, "Program ", program), h("label", {}, "Trials ", trials), h("label", {}, "Seed ", seed)),
        h("div", { class: "row" }, h("label", {}, "Faults ", faults), h("label", {}, "Cell ", vary), h("label", {}, "Monitor ", monitor), h("label", {}, "Robot ", robot)),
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

export async function campaignPage(main, scope, id) {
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
    head.replaceChildren(h("p", {}, statusPill(c.status), " ", c.reason || "", " · ", `${c.request.trials} trials, seed ${c.request.seed}, monitor ${c.request.monitor}${c.request.robot ? `, robot ${c.request.robot}` : ""} `, cancel), c.status === "running" ? progressBar(c) : "");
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
