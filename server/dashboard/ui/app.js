// Reprise dashboard: plain JavaScript, no build step, no library;
// native ES modules, this one the start.
//
// Pages (the part of the address after #): runs (start a run, post a program, the runs),
// runs/ID (one run, live over its event stream), rules, campaigns, campaigns/ID.
// Everything the service sends goes into the page as text (textContent), never as HTML.
// With a token (the field at the top, kept in this tab's session storage) every request
// carries it; the event stream and the pictures are read with fetch for that reason
// (EventSource and <img src> cannot send it).
//
// Modules: api.js (the service's client), dom.js (helpers), scope.js (what a page runs
// while shown), router.js (the pages by address), page-runs.js, page-run.js (with
// run-words.js, proof.js), page-rules.js, page-campaigns.js.
import { $ } from "./dom.js";
import { TOKEN_KEY, token, forget, pollHealth } from "./api.js";
import { every } from "./scope.js";
import { route } from "./router.js";

document.addEventListener("DOMContentLoaded", () => {
  const input = $("#token");
  input.value = token();
  input.addEventListener("change", () => {
    if (input.value) sessionStorage.setItem(TOKEN_KEY, input.value);
    else sessionStorage.removeItem(TOKEN_KEY);
    forget();
    pollHealth();
    if ($("#page [role=alert]")) route(); // it was refused: ask again, with the token
  });
  $("#token-form").addEventListener("submit", (e) => e.preventDefault());
  window.addEventListener("hashchange", route);
  every(5000, pollHealth);
  route();
});
