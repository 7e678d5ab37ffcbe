// A run's events in words: the timeline's summaries, the story's sentences, the
// simulator's ground truth at the end.
import { plural, seconds } from "./dom.js";

export const SUMMARY = {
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

/** One sentence for each thing a person wants told, in the paper's words (none for the
 *  routine events: those are in the timeline). */
export function storyLine(e, state) {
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
export function groundTruth(run) {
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
