// report.html's episode viewer: filters the inlined episode index, loads an episode's details on demand from
// report_files/ (as <script> tags, the one way a file:// page may read files beside it) and shows one or two
// episodes side by side. Every model-written string goes in as text, never as markup.
"use strict";
(function () {
  const index = JSON.parse(document.getElementById("episode-index").textContent);
  const episodes = index.episodes;
  const byId = new Map(episodes.map((e) => [e.id, e]));
  const details = new Map();
  const loading = new Map();
  const FILTERS = ["model", "condition", "describer", "task", "level", "outcome"];
  const COLUMNS = [["#", (e) => e.id], ["task", (e) => e.task], ["level", (e) => e.level], ["seed", (e) => e.seed],
    ["model", (e) => e.model], ["condition", (e) => e.condition], ["describer", (e) => e.describer],
    ["outcome", null], ["steps", (e) => e.steps], ["completion tokens", (e) => e.completion_tokens],
    ["s", (e) => e.seconds]];
  const state = { filters: {}, open: null, with: null };

  const viewer = {
    ready: false,
    chunksLoaded: () => Array.from(loading.keys()).filter((n) => loading.get(n).done),
    receive(chunk, list) {
      for (const d of list) details.set(d.id, d);
      const entry = loading.get(chunk);
      if (entry) { entry.done = true; entry.resolve(); }
    },
  };
  window.nlapViewer = viewer;

  function el(tag, attrs, ...children) {
    const node = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (v === null || v === undefined || v === false) continue;
      if (k.startsWith("on")) node.addEventListener(k.slice(2), v); else node.setAttribute(k, v === true ? "" : v);
    }
    for (const c of children.flat(Infinity)) {
      if (c === null || c === undefined) continue;
      node.append(c instanceof Node ? c : document.createTextNode(String(c)));
    }
    return node;
  }

  const outcome = (e) => (e.success ? "success" : `failed: ${e.reason || "unknown"}`);
  const verdict = (e) => el("span", { class: e.success ? "ok" : "fail" }, outcome(e));
  const point = (p) => (p && typeof p === "object" ? `(${p.x}, ${p.y})` : "-");
  const json = (v) => JSON.stringify(v, null, 1);

  function loadChunk(n) {
    if (!loading.has(n)) {
      const entry = { done: false };
      entry.promise = new Promise((resolve, reject) => {
        entry.resolve = resolve;
        const script = el("script", { src: index.chunk_path.replace("{n}", String(n).padStart(4, "0")) });
        script.onerror = () => {
          loading.delete(n);
          reject(new Error(`${script.getAttribute("src")} is missing: rerun \`nlap report\` on this run folder`));
        };
        document.head.append(script);
      });
      loading.set(n, entry);
    }
    return loading.get(n).promise;
  }

  async function detailOf(id) {
    if (!details.has(id)) await loadChunk(byId.get(id).chunk);
    return details.get(id);
  }

  function matches(e) {
    for (const key of FILTERS) {
      const want = state.filters[key];
      if (!want) continue;
      if (key === "outcome") {
        if (want === "failed" ? e.success : outcome(e) !== want) return false;
      } else if (String(e[key]) !== want) return false;
    }
    return true;
  }

  function buildFilters() {
    const form = document.getElementById("filters");
    for (const key of FILTERS) {
      let values;
      if (key === "outcome") {
        const reasons = [...new Set(episodes.filter((e) => !e.success).map(outcome))].sort();
        values = ["success", "failed", ...reasons];
      } else {
        values = [...new Set(episodes.map((e) => String(e[key])))].sort();
      }
      const select = el("select", { name: key, onchange: () => { state.filters[key] = select.value; update(); } },
        el("option", { value: "" }, `all (${values.length})`),
        values.map((v) => el("option", { value: v }, v === "failed" ? "failed (any reason)" : v)));
      form.append(el("label", {}, key, select));
    }
    form.append(el("button", { type: "button", onclick: () => { state.filters = {}; update(); } }, "clear"));
    form.addEventListener("submit", (event) => event.preventDefault());
  }

  function renderList() {
    const shown = episodes.filter(matches);
    const body = document.querySelector("#episode-list tbody");
    const rows = document.createDocumentFragment();
    for (const e of shown) {
      const cells = COLUMNS.map(([, get]) => el("td", {}, get ? get(e) : verdict(e)));
      rows.append(el("tr", {
        "data-id": e.id, tabindex: 0, class: e.id === state.open ? "open" : null,
        onclick: () => openEpisode(e.id),
        onkeydown: (event) => { if (event.key === "Enter") openEpisode(e.id); },
      }, cells));
    }
    body.replaceChildren(rows);
    document.getElementById("episode-count").textContent =
      shown.length === episodes.length ? String(episodes.length) : `${shown.length} of ${episodes.length}`;
    for (const select of document.querySelectorAll("#filters select")) select.value = state.filters[select.name] || "";
  }

  function metaList(d) {
    const s = d.seconds || {};
    const rows = [
      ["modes", d.modes ? json(d.modes) : null], ["constraint", d.constraint ? json(d.constraint) : null],
      ["tokens", `prompt ${d.prompt_tokens ?? "-"} (reused ${d.prompt_tokens_reused ?? 0}), completion ${d.completion_tokens ?? "-"}`],
      ["finish", d.finish_reason], ["seconds", Object.entries(s).map(([k, v]) => `${k} ${v}`).join(", ")],
      ["example", d.example_task], ["backend", d.backend], ["fingerprint", d.fingerprint],
      ["plan error", d.plan_error], ["transcript", d.transcript],
    ];
    return el("dl", { class: "meta" }, rows.filter(([, v]) => v !== null && v !== undefined && v !== "")
      .map(([k, v]) => [el("dt", {}, k), el("dd", {}, v)]));
  }

  function planTable(plan) {
    const actions = (plan && plan.actions) || [];
    if (!actions.length) return el("p", {}, "no actions");
    return el("table", { class: "plan" },
      el("thead", {}, el("tr", {}, ["#", "type", "object id", "from", "to", "rotation"].map((h) => el("th", {}, h)))),
      el("tbody", {}, actions.map((a, i) => el("tr", {}, [i + 1, a.action_type, a.target_object_id ?? "-",
        point(a.from), point(a.to), a.rotation ?? "-"].map((c) => el("td", {}, c))))));
  }

  function stepsTable(steps) {
    if (!steps || !steps.length) return el("p", {}, "no step executed");
    return el("table", { class: "steps" },
      el("thead", {}, el("tr", {}, ["#", "planned", "moved", "issues", "result"].map((h) => el("th", {}, h)))),
      el("tbody", {}, steps.map((s) => {
        const p = s.planned || {};
        const result = s.result || {};
        return el("tr", {}, [s.index + 1, `${p.action_type || "?"} id ${p.target_object_id ?? "-"} ${point(p.from)} -> ${point(p.to)}`,
          (s.moved || []).join(", ") || "nothing", (s.issues || []).join(", ") || "-",
          result.reason || (result.success ? "success" : "-")].map((c) => el("td", {}, c)));
      })));
  }

  function pane(d) {
    const parts = [
      el("h4", {}, `${d.model} ${d.condition === "-" ? "" : d.condition} [${d.describer}]`),
      el("p", {}, verdict(d), d.detail ? ` ${d.detail}` : ""),
      metaList(d),
    ];
    if (d.gif) parts.push(el("h5", {}, "top view after each action"), el("img", { class: "gif", src: d.gif, alt: "top view per action" }));
    parts.push(el("h5", {}, "parsed plan"), planTable(d.plan));
    if (d.steps_detail) parts.push(el("h5", {}, "executed steps"), stepsTable(d.steps_detail));
    if (d.reasoning && d.reasoning.length) parts.push(el("h5", {}, "reasoning"), el("ol", { class: "reasoning" }, [].concat(d.reasoning).map((r) => el("li", {}, r))));
    parts.push(el("h5", {}, "raw output"), el("pre", { class: "raw-output" }, d.raw_output ?? "(none: no model)"));
    if (d.program) parts.push(el("p", { class: "program" }, `program: ${json(d.program)}`));
    if (d.rounds && d.rounds.length) {
      parts.push(el("h5", {}, `closed loop: ${d.rounds.length} round${d.rounds.length === 1 ? "" : "s"}`),
        d.rounds.map((r, i) => el("details", { class: "round" },
          el("summary", {}, `round ${i + 1}: ${r.done ? "done (empty plan)" : r.issues === null || r.issues === undefined ? "no action ran" : (r.issues.length ? r.issues.join(", ") : "ok")}`),
          i ? el("pre", { class: "round-message" }, r.message || "") : null,
          el("pre", { class: "raw-output" }, r.raw_output || ""))));
    }
    if (d.vote) parts.push(el("p", {}, `self-consistency vote: ${json(d.vote)}`));
    if (d.sample_texts && d.sample_texts.length > 1) {
      parts.push(d.sample_texts.map((t, i) => el("details", {}, el("summary", {}, `sample ${i + 1}`), el("pre", {}, t))));
    }
    if (d.prompt) {
      parts.push(el("details", { class: "system-prompt" }, el("summary", {}, "system prompt"), el("pre", {}, d.prompt.system || "")),
        el("details", { class: "user-prompt" }, el("summary", {}, "user prompt"), el("pre", {}, d.prompt.user || "")));
    }
    if (d.description) parts.push(el("details", {}, el("summary", {}, "scene description"), el("pre", {}, d.description)));
    return el("div", { class: "pane", "data-id": d.id }, parts);
  }

  async function renderView() {
    const view = document.getElementById("episode-view");
    if (state.open === null || !byId.has(state.open)) { view.hidden = true; view.replaceChildren(); return; }
    const e = byId.get(state.open);
    const others = episodes.filter((o) => o.id !== e.id && o.task === e.task && o.level === e.level && o.seed === e.seed);
    const compare = el("select", { name: "with", onchange: () => { state.with = compare.value === "" ? null : Number(compare.value); update(); } },
      el("option", { value: "" }, others.length ? "(none)" : "(no other run of this episode)"),
      others.map((o) => el("option", { value: o.id, selected: o.id === state.with }, `${o.model} ${o.condition} [${o.describer}]: ${outcome(o)}`)));
    view.replaceChildren(el("div", { class: "view-head" },
      el("h3", {}, `${e.task} ${e.level} seed ${e.seed}`),
      el("label", {}, "side by side with ", compare),
      el("button", { type: "button", class: "close", onclick: () => { state.open = null; state.with = null; update(); } }, "close")),
    el("p", {}, "loading ..."));
    view.hidden = false;
    const wanted = [state.open, ...(state.with !== null && byId.has(state.with) ? [state.with] : [])];
    try {
      const shown = await Promise.all(wanted.map(detailOf));
      if (state.open !== wanted[0]) return; // another episode was opened meanwhile
      view.lastChild.replaceWith(el("div", { class: "panes" }, shown.map(pane)));
    } catch (error) {
      view.lastChild.replaceWith(el("p", { class: "error" }, error.message));
    }
  }

  function writeHash() {
    const params = new URLSearchParams();
    for (const key of FILTERS) if (state.filters[key]) params.set(key, state.filters[key]);
    if (state.open !== null) params.set("open", state.open);
    if (state.with !== null) params.set("with", state.with);
    const hash = params.toString() ? `#episodes?${params}` : "";
    if (hash && location.hash !== hash) history.replaceState(null, "", hash);
    else if (!hash && location.hash.startsWith("#episodes?")) history.replaceState(null, "", "#episodes");
  }

  function readHash() {
    if (!location.hash.startsWith("#episodes?")) return;
    const params = new URLSearchParams(location.hash.slice("#episodes?".length));
    state.filters = {};
    for (const key of FILTERS) if (params.get(key)) state.filters[key] = params.get(key);
    state.open = params.has("open") ? Number(params.get("open")) : null;
    state.with = params.has("with") ? Number(params.get("with")) : null;
  }

  function update() {
    renderList();
    writeHash();
    return renderView();
  }

  function openEpisode(id) {
    state.open = id;
    state.with = null;
    update().then(() => document.getElementById("episode-view").scrollIntoView({ block: "nearest" }));
  }

  const thead = document.querySelector("#episode-list thead");
  thead.append(el("tr", {}, COLUMNS.map(([h]) => el("th", {}, h))));
  buildFilters();
  readHash();
  window.addEventListener("hashchange", () => { readHash(); update(); });
  update();
  viewer.ready = true;
  viewer.renderMs = performance.now();
  document.documentElement.dataset.ready = "1";
})();
