// The discoveries page (#/discoveries: the discoveries) and one discovery's page
// (#/discoveries/ID: what it is doing, then each rule it proposes with its support, an
// "Accept" that adds it as POST /rules would, what it could not recover, and its plot).
import { h, when, statusPill, errorBox } from "./dom.js";
import { api, pictureUrl, programs, rules } from "./api.js";
import { every } from "./scope.js";

export async function discoveriesPage(main, scope) {
  const progs = await programs(true);
  const names = Object.fromEntries(progs.map((p) => [p.id, p.name]));
  const table = h("table", { id: "discoveries" });
  main.append(h("h1", {}, "Discoveries"),
    h("p", { class: "muted" }, "Recovery rules searched for in simulation, each proven on trials it was not found on. Start one from a halted run (\"Find a rule for this\") or with POST /discoveries."),
    table);
  scope.onLeave(every(2000, async () => {
    const list = await api("GET", "/discoveries");
    table.replaceChildren(h("tr", {}, ["discovery", "status", "program", "faults", "started"].map((c) => h("th", {}, c))),
      ...list.slice().reverse().map((d) => h("tr", { class: "link", onclick: () => (location.hash = `#/discoveries/${d.id}`) },
        h("td", { class: "mono" }, d.id), h("td", {}, statusPill(d.status)), h("td", {}, names[d.program_id] || d.program_id),
        h("td", {}, d.request.faults.join(", ")), h("td", {}, when(d.created)))));
  }));
}

const rate = (c) => (c && c.trials ? `${c.placed}/${c.trials} (${Math.round(100 * c.rate)} %, 95 % ${Math.round(100 * c.interval[0])}-${Math.round(100 * c.interval[1])})` : "-");

export async function discoveryPage(main, scope, id) {
  const head = h("div");
  const body = h("div", { id: "discovery-report" });
  main.append(h("h1", {}, "Discovery ", h("span", { class: "mono" }, id)), head, body);
  let drawn = false;
  scope.onLeave(every(1000, async () => {
    if (drawn) return;
    const d = await api("GET", `/discoveries/${encodeURIComponent(id)}`);
    const cancel = d.status === "running" ? h("button", { id: "discovery-cancel", class: "danger", onclick: async () => {
      cancel.disabled = true;
      try { await api("POST", `/discoveries/${encodeURIComponent(id)}/cancel`); } catch (e) { head.append(errorBox(e)); }
    } }, "Cancel") : "";
    head.replaceChildren(h("p", {}, statusPill(d.status), " ", d.reason || "", " · faults ", d.request.faults.join(", "), ` · ${d.request.trials} trials, seed ${d.request.seed} `, cancel),
      d.status === "running" ? h("pre", { id: "discovery-progress", class: "muted" }, d.progress.slice(-8).join("\n") || "starting") : "");
    if (d.report) { drawn = true; await drawReport(body, d); }
  }));
}

function proposalBox(d, p) {
  const name = p.name;
  const said = h("span", { class: "muted" });
  const accept = h("button", { class: "accept", dataset: { rule: name }, onclick: async () => {
    accept.disabled = true;
    try {
      const r = await api("POST", `/discoveries/${encodeURIComponent(d.id)}/accept`, { rule: name });
      said.textContent = ` added: rule set version ${r.version}`;
      await rules(true);
    } catch (e) { accept.disabled = false; said.replaceChildren(errorBox(e)); }
  } }, "Accept");
  return h("div", { class: "proposal panel", dataset: { rule: name } },
    h("h3", {}, statusPill(p.accepted ? "proven" : "refused"), ` ${p.fault_type}: to obtain that ${p.goal}`),
    h("pre", { class: "rule mono" }, p.rule),
    h("ul", {},
      p.kind === "stop" ? h("li", {}, `a stop at the first sign: it fired in ${p.fired.held_out} held-out trials`) : h("li", {}, `fixed ${p.fixed.placed} of ${p.fixed.of} trials it was found on`),
      h("li", {}, `held out: ${rate(p.held_out.before)} without, ${rate(p.held_out.after)} with it`),
      h("li", {}, `harm: ${p.harm.join("; ") || "none found"}`),
      h("li", {}, "found on: ", h("code", {}, p.found_on))),
    h("p", {}, accept, said));
}

async function drawReport(box, d) {
  const r = d.report;
  const plot = h("div", { class: "plots" });
  const unfixed = r.unfixed.map((u) => h("li", {}, `${u.fault_type} (${u.trials} trials, ${u.goals.join(", ") || "no goal"}): ${u.why}; ${u.tried.length} candidates tried. The halt said: ${u.reason}`));
  box.replaceChildren(
    h("section", {}, h("h2", {}, "The campaign it started from"), h("p", {}, `${r.campaign.trials} trials: ` + Object.entries(r.campaign.outcomes).map(([k, v]) => `${k} ${v}`).join(" · ") + ` · ${r.runs} runs in ${r.seconds} s`)),
    h("section", {}, h("h2", {}, "Recovery rules"), r.proposals.length ? r.proposals.map((p) => proposalBox(d, p)) : h("p", { class: "muted" }, "None found.")),
    h("section", {}, h("h2", {}, "Not recovered"), unfixed.length ? h("ul", {}, unfixed) : h("p", { class: "muted" }, "Nothing."),
      r.unfixed.filter((u) => u.stop).map((u) => proposalBox(d, u.stop))),
    h("section", {}, h("h2", {}, "Held-out trials, placed"), plot,
      h("table", {}, h("tr", {}, ["fault", "before", "after"].map((c) => h("th", {}, c))),
        Object.keys(r.before).map((t) => h("tr", {}, h("td", {}, t), h("td", {}, rate(r.before[t])), h("td", {}, rate(r.after[t])))))));
  try {
    plot.append(h("img", { alt: "placed by fault type, before and after", src: await pictureUrl(`/discoveries/${d.id}/placed_by_fault.png`) }));
  } catch (e) { plot.append(h("p", { class: "muted" }, e.message)); }
}
