// What the page shown now runs (timers, streams), stopped when it is left.

/** What the page shown now must stop when it is left (timers, streams): each page gets
 *  a scope of its own, so a page still loading when another is asked for stops too. */
export class Scope {
  constructor() { this.alive = true; this.stops = []; }
  onLeave(stop) { if (this.alive) this.stops.push(stop); else stop(); }
  leave() { this.alive = false; for (const stop of this.stops.splice(0)) stop(); }
}

export function every(ms, fn) {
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
