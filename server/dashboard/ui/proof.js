// A recovery decision's proof, and the rules in force at a version, as a run's timeline
// shows them.
import { h, errorBox } from "./dom.js";
import { api, rules } from "./api.js";

/** A recovery decision's proof: the goal, the rule (its text, its version), the bindings,
 *  the conditions that held, what was computed, the actions, and nested subgoals. */
export function proofTree(node) {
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
export function rulesInForce(version) {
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
