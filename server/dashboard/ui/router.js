// The pages, by the part of the address after #: runs, runs/ID, rules, campaigns,
// campaigns/ID, discoveries, discoveries/ID (anything else: runs); each drawn in a scope
// of its own.
import { $, h, errorBox } from "./dom.js";
import { Scope } from "./scope.js";
import { runsPage } from "./page-runs.js";
import { runPage } from "./page-run.js";
import { rulesPage } from "./page-rules.js";
import { campaignsPage, campaignPage } from "./page-campaigns.js";
import { discoveriesPage, discoveryPage } from "./page-discoveries.js";

let shown = new Scope();

export async function route() {
  shown.leave();
  const scope = (shown = new Scope());
  const [page, id] = (location.hash.replace(/^#\/?/, "") || "runs").split("/");
  for (const a of document.querySelectorAll("header nav a[data-page]")) a.classList.toggle("active", a.dataset.page === page);
  const main = h("div"); // drawn apart, shown while its scope is the one shown
  $("#page").replaceChildren(main);
  const pages = { runs: id ? runPage : runsPage, rules: rulesPage, campaigns: id ? campaignPage : campaignsPage, discoveries: id ? discoveryPage : discoveriesPage };
  try {
    await (Object.hasOwn(pages, page) ? pages[page] : runsPage)(main, scope, id && decodeURIComponent(id)); // #/toString too
  } catch (e) {
    if (scope.alive) main.append(errorBox(e));
  }
}
