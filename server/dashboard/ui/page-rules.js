// The rules page (#/rules): add a rule (its errors at their line), the rules in force.
import { h, errorBox, linesOf, caret, sourceView } from "./dom.js";
import { api, rules } from "./api.js";

export async function rulesPage(main, scope) {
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
