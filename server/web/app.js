// The dashboard (server/web.h): the jobs with live progress, a job's report and a live 3-D preview of
// its model, and a new fit from an uploaded dataset with the fit options as a form. Plain ES modules,
// no framework; every value from the server goes into the page as text (textContent), never as HTML.
// Routes: #/ (jobs), #/jobs/ID (one job), #/new (a new fit).

import { api, ApiError, fetchBytes, postBytes, sessionExpiry, signOut, startSession, uploadDataset } from "./api.js";
import { DEFAULT_SCENE, Preview } from "./preview.js";

const main = document.getElementById("main");
const MAX_STREAMS = 4;  // event streams at once: a browser keeps 6 connections per server
let cleanups = [];      // what the current view must stop when the page moves on

// ---- small helpers ----
function h(tag, attributes = {}, ...children) {
  const element = document.createElement(tag);
  for (const [key, value] of Object.entries(attributes)) {
    if (value === undefined || value === null || value === false) continue;
    if (key.startsWith("on")) element.addEventListener(key.slice(2), value);
    else if (key === "class") element.className = value;
    else element.setAttribute(key, value === true ? "" : value);
  }
  for (const child of children.flat()) if (child !== null && child !== undefined) element.append(child instanceof Node ? child : String(child));
  return element;
}

// Replaces an element's children, leaving out the empty ones (null, false: parts a state does not show).
function fill(element, ...children) {
  element.replaceChildren(...children.flat().filter((c) => c !== null && c !== undefined && c !== false));
}

const fmt = {
  rms: (x) => (typeof x === "number" && x >= 0 ? x.toFixed(4) : "–"),
  duration(seconds) {
    if (typeof seconds !== "number" || !isFinite(seconds) || seconds < 0) return "–";
    if (seconds < 60) return `${Math.round(seconds)} s`;
    if (seconds < 3600) return `${Math.floor(seconds / 60)} min ${Math.round(seconds % 60)} s`;
    return `${Math.floor(seconds / 3600)} h ${Math.round((seconds % 3600) / 60)} min`;
  },
  time: (text) => (text ? new Date(text).toLocaleString() : "–"),
  bytes(n) {
    if (n < 1024) return `${n} B`;
    if (n < 1 << 20) return `${(n / 1024).toFixed(1)} KiB`;
    if (n < 1 << 30) return `${(n / (1 << 20)).toFixed(1)} MiB`;
    return `${(n / (1 << 30)).toFixed(2)} GiB`;
  },
};

function notice(message, kind = "error") {
  return h("p", { class: kind, role: "alert" }, message);
}

function fraction(job) {
  if (job.state === "succeeded") return 1;
  const p = job.progress || {};
  if (typeof p.done === "number") return p.done;
  if (p.images_total) return p.images_done / p.images_total;
  return 0;
}

// What a job is doing, in a line.
function progressText(job) {
  const p = job.progress || {};
  if (job.state === "queued") return "waiting for the device";
  if (job.state === "failed") return job.error?.message ?? "failed";
  if (job.state === "cancelled") return "cancelled";
  if (job.state === "succeeded") return `done in ${fmt.duration(job.result?.seconds)}`;
  if (p.stage === "fitting")
    return `level ${p.level_index + 1} of ${p.levels_total} (mip ${p.level}) · tile ${p.tile + 1}/${p.tiles} · round ${p.round} · RMS ${fmt.rms(p.rms)}`;
  if (p.stage === "building the level store") return `building the level store: ${p.images_done} of ${p.images_total} images`;
  return p.stage ?? "starting";
}

const eta = (job) => (job.state === "running" ? fmt.duration(job.progress?.eta) : "–");

function progressBar(job) {
  return h("progress", { max: 1, value: fraction(job).toFixed(4), class: `state-${job.state}` });
}

function stateBadge(state) {
  return h("span", { class: `badge state-${state}`, "data-state": state }, state);
}

async function allPages(path, key) {
  const items = [];
  let token = "";
  for (let page = 0; page < 20; ++page) {
    const answer = await api("GET", `${path}?page_size=1000${token ? `&page_token=${encodeURIComponent(token)}` : ""}`);
    items.push(...answer[key]);
    if (!answer.next_page_token) break;
    token = answer.next_page_token;
  }
  return items;
}

async function datasetNames() {
  const names = {};
  for (const d of await allPages("/v1/datasets", "datasets")) names[d.id] = d.name ?? d.id.slice(0, 12);
  return names;
}

// An event stream of one job (GET /v1/jobs/{id}/events): onJob for every state; closed when the job is done.
function watchJob(id, onJob) {
  const source = new EventSource(`/v1/jobs/${id}/events`);
  source.addEventListener("job", (event) => {
    const job = JSON.parse(event.data);
    onJob(job);
    if (job.done) source.close();
  });
  source.onerror = () => {
    if (source.readyState === EventSource.CLOSED) return;
  };
  return () => source.close();
}

// ---- the jobs ----
async function showJobs() {
  const table = h("table", { id: "jobs" },
    h("thead", {}, h("tr", {}, ...["Job", "Dataset", "State", "Progress", "", "ETA", "Created"].map((t) => h("th", {}, t)))),
    h("tbody"));
  const empty = h("p", { class: "muted", id: "no-jobs", hidden: true }, "No jobs yet: start one with ", h("a", { href: "#/new" }, "New fit"), ".");
  fill(main, h("h1", {}, "Jobs"), table, empty);
  const rows = new Map();
  const streams = new Map();
  let names = await datasetNames();

  function update(job) {
    let row = rows.get(job.id);
    if (!row) {
      row = h("tr", { "data-job": job.id });
      rows.set(job.id, row);
    }
    fill(row, 
      h("td", {}, h("a", { href: `#/jobs/${job.id}`, class: "job-link" }, job.id.slice(0, 8))),
      h("td", {}, names[job.dataset] ?? job.dataset.slice(0, 12)),
      h("td", {}, stateBadge(job.state)),
      h("td", {}, progressBar(job)),
      h("td", { class: "progress-text" }, progressText(job)),
      h("td", {}, eta(job)),
      h("td", {}, fmt.time(job.created_at)));
  }

  async function refresh() {
    const jobs = (await allPages("/v1/jobs", "jobs")).reverse();  // newest first
    if (jobs.some((j) => !(j.dataset in names))) names = await datasetNames();
    const body = table.tBodies[0];
    const seen = new Set();
    for (const job of jobs) {
      seen.add(job.id);
      if (!streams.has(job.id)) update(job);
      if (!job.done && !streams.has(job.id) && streams.size < MAX_STREAMS)
        streams.set(job.id, watchJob(job.id, (j) => {
          update(j);
          if (j.done) streams.delete(j.id);
        }));
    }
    for (const [id, row] of rows) if (!seen.has(id)) row.remove(), rows.delete(id);
    fill(body, ...jobs.map((j) => rows.get(j.id)));
    empty.hidden = jobs.length > 0;
  }
  await refresh();
  const timer = setInterval(() => refresh().catch(() => {}), 3000);
  cleanups.push(() => clearInterval(timer), () => streams.forEach((close) => close()));
}

// ---- one job ----
async function showJob(id) {
  let job;
  try {
    job = await api("GET", `/v1/jobs/${id}`);
  } catch (e) {
    fill(main, h("h1", {}, "Job"), notice(e.message));
    return;
  }
  const names = await datasetNames();
  const status = h("section", { id: "job-status" });
  const actions = h("div", { class: "actions" });
  const report = h("section", { id: "job-report" });
  const previewSection = h("section", { id: "preview-section" });
  fill(main, h("h1", {}, "Job ", h("code", {}, id)), status, actions, report, previewSection);

  function renderStatus(j) {
    fill(status, 
      h("p", {}, stateBadge(j.state), " ", h("span", { class: "muted" }, `dataset ${names[j.dataset] ?? j.dataset}`)),
      h("div", { class: "progress-line" }, progressBar(j), h("span", { id: "job-progress-text" }, progressText(j)),
        h("span", { class: "muted" }, `ETA ${eta(j)}`)),
      j.state === "failed" ? notice(`${j.error?.code}: ${j.error?.message}`) : null,
      settingsTable(j.options));
    const buttons = [];
    if (!j.done)
      buttons.push(h("button", { id: "cancel-job", type: "button", onclick: async (event) => {
        event.target.disabled = true;
        try {
          renderStatus(await api("POST", `/v1/jobs/${id}:cancel`));
        } catch (e) {
          actions.append(notice(e.message));
        }
      } }, j.cancel_requested ? "Cancelling…" : "Cancel"));
    if (j.state === "succeeded") buttons.push(h("a", { id: "download-model", class: "button", href: `/v1/jobs/${id}/model`, download: `${id}.btfm` }, `Download the model (${fmt.bytes(j.result?.model?.bytes ?? 0)})`));
    fill(actions, ...buttons);
  }
  renderStatus(job);
  if (!job.done) {
    await new Promise((resolve) => {
      const close = watchJob(id, (j) => {
        job = j;
        renderStatus(j);
        if (j.done) resolve();
      });
      cleanups.push(close, resolve);
    });
    if (!main.contains(status)) return;  // the page moved on
  }
  if (job.state !== "succeeded") return;
  const r = await api("GET", `/v1/jobs/${id}/report`);
  renderReport(report, r);
  renderPreview(previewSection, id);
}

function settingsTable(options) {
  const entries = Object.entries(options ?? {});
  if (!entries.length) return null;
  return h("details", { class: "settings" }, h("summary", {}, "Settings"),
    h("table", { id: "job-settings" }, h("tbody", {}, entries.map(([k, v]) => h("tr", {}, h("th", {}, k), h("td", {}, JSON.stringify(v)))))));
}

function renderReport(section, r) {
  const base = r.files.base;
  const rendered = {};
  for (const e of r.rendered_error ?? []) rendered[e.level] = e;
  const levels = [...r.levels].sort((a, b) => a.level - b.level);
  const holdout = levels.some((l) => typeof l.holdout_rms === "number");
  const between = (e, filter) => e?.between_texels?.[filter]?.rms;
  fill(section, 
    h("h2", {}, "Error per level"),
    h("table", { id: "levels" },
      h("thead", {}, h("tr", {}, h("th", {}, "Level"), h("th", {}, "Size"), h("th", {}, "RMS (texel centres)"),
        holdout ? h("th", {}, "Held-out RMS") : null, h("th", {}, "Rendered, texel filter"), h("th", {}, "Rendered, parameter filter"),
        h("th", {}, "Time"))),
      h("tbody", {}, levels.map((l) => h("tr", {},
        h("td", {}, l.level), h("td", {}, `${l.width}×${l.height}`), h("td", {}, fmt.rms(l.rms)),
        holdout ? h("td", {}, fmt.rms(l.holdout_rms)) : null,
        h("td", {}, fmt.rms(between(rendered[l.level], "texels"))),
        h("td", {}, fmt.rms(between(rendered[l.level], "parameters"))),
        h("td", {}, fmt.duration(l.seconds)))))),
    h("p", { class: "muted" }, "Rendered error: the model between texels as the viewer filters it (its texels' values blended, or its parameters), against the measured data filtered the same way; RMS at texel centres is what the fit minimised."),
    h("h2", {}, "Convergence"),
    r.files.names.includes("convergence.svg") ? h("img", { id: "convergence", src: `${base}convergence.svg`, alt: "RMS per L-BFGS iteration, per level" }) : null,
    h("h2", {}, "Measured, model and error"),
    h("div", { class: "samples" }, (r.images?.comparison?.samples ?? []).map((s) => h("figure", { class: "sample" },
      ...["measured", "model", "error"].map((kind) => h("img", { class: `report-image ${kind}`, src: base + s[kind], alt: `${kind}, sample ${s.sample}` })),
      h("figcaption", {}, `sample ${s.sample}: RMS ${fmt.rms(s.rms)}, largest error ${fmt.rms(s.max_abs_error)}`,
        s.measured_exr ? h("span", {}, " · float: ", ...["measured", "model", "error"].flatMap((kind, i) =>
          [i ? ", " : "", h("a", { href: base + s[`${kind}_exr`], download: s[`${kind}_exr`] }, kind)])) : null)))),
    h("p", { class: "muted" }, comparisonNote(r.images?.comparison)));
}

function comparisonNote(c) {
  if (!c) return "";
  const range = c.display_range ?? 1;
  const shown = range > 1 ? `Values shown divided by ${range.toPrecision(3)} (the data's 99.9th percentile: HDR). ` : "";
  return `${shown}Error images: absolute difference, white at ${(c.error_full_scale * range).toPrecision(3)}; the .exr copies hold the values unscaled (error: model − measured, signed).`;
}

// The live preview: the scene's controls beside a WebGL2 canvas.
function renderPreview(section, id) {
  const canvas = h("canvas", { id: "preview", width: 512, height: 512 });
  const status = h("p", { id: "preview-status", class: "muted" }, "Loading the model…");
  let preview;
  try {
    preview = new Preview(canvas);
  } catch (e) {
    fill(section, h("h2", {}, "Preview"), notice(e.message));
    return;
  }
  const s = preview.scene;
  let pending = false;
  const redraw = () => {
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => {
      pending = false;
      preview.render();
    });
  };
  const slider = (label, key, min, max, step, get, set) => {
    const input = h("input", { type: "range", id: `preview-${key}`, min, max, step, value: get() });
    const value = h("output", {}, get());
    input.addEventListener("input", () => {
      set(Number(input.value));
      value.textContent = input.value;
      redraw();
    });
    return h("label", {}, label, input, value);
  };
  const select = (label, key, choices, value, onChange) => {
    const element = h("select", { id: `preview-${key}` }, choices.map(([v, text]) => h("option", { value: v, selected: v === value }, text)));
    element.addEventListener("change", () => onChange(element.value));
    return h("label", {}, label, element);
  };
  let filter = "";
  // A texture map (btf-texture's .exr) of this model: read by the server (the library's reader and its
  // check against the model), then drawn through; "no map" repeats the model again.
  const mapStatus = h("output", { id: "preview-map-status" }, "none");
  const mapInput = h("input", { type: "file", id: "preview-texture-map", accept: ".exr,image/x-exr" });
  mapInput.addEventListener("change", async () => {
    const file = mapInput.files[0];
    if (!file) return;
    canvas.dataset.mapped = "loading";
    mapStatus.textContent = `reading ${file.name}…`;
    try {
      preview.setTextureMap(await postBytes(`/v1/jobs/${id}/texture-map:decode`, file));
      mapStatus.textContent = `${file.name}: ${preview.mapSize.width}×${preview.mapSize.height} texels`;
      canvas.dataset.mapped = "true";
      redraw();
    } catch (e) {
      fill(mapStatus, notice(`${file.name}: ${e.message}`));
      canvas.dataset.mapped = "failed";
    }
    mapInput.value = "";
  });
  const noMap = h("button", { type: "button", id: "preview-no-map", onclick: () => {
    preview.setTextureMap(null);
    mapStatus.textContent = "none";
    canvas.dataset.mapped = "false";
    redraw();
  } }, "no map");
  const controls = h("div", { class: "preview-controls" },
    select("Mesh", "mesh", [["plane", "plane"], ["sphere", "sphere"]], s.mesh, (v) => ((s.mesh = v), redraw())),
    select("Filter", "filter", [["", "the fit's choice"], ["texels", "texels (exact)"], ["parameters", "parameters (fast)"]], "", (v) => {
      filter = v;
      load();
    }),
    slider("Exposure (log₂)", "exposure", -6, 6, 0.25, () => Math.log2(s.exposure), (v) => (s.exposure = 2 ** v)),
    slider("Tiling", "tiling", 1, 16, 1, () => s.tiling, (v) => (s.tiling = v)),
    slider("Light θ", "light-theta", 1, 89, 1, () => s.light.theta, (v) => (s.light.theta = v)),
    slider("Light φ", "light-phi", 0, 359, 1, () => s.light.phi, (v) => (s.light.phi = v)),
    slider("Camera θ", "camera-theta", 1, 89, 1, () => s.camera.theta, (v) => (s.camera.theta = v)),
    slider("Camera φ", "camera-phi", 0, 359, 1, () => s.camera.phi, (v) => (s.camera.phi = v)),
    h("label", {}, h("input", { type: "checkbox", id: "preview-show-light", checked: s.showLight, onchange: (e) => ((s.showLight = e.target.checked), redraw()) }), "show the light"),
    h("div", { class: "preview-map" }, h("label", { for: "preview-texture-map" }, "Texture map"), mapInput, noMap, mapStatus),
    h("p", { class: "muted" }, "Drag to orbit the camera, shift-drag to move the light, wheel to zoom."));
  fill(section, h("h2", {}, "Preview"), h("div", { class: "preview" }, canvas, controls), status);
  preview.attachControls(redraw);
  // For scripts and tests: the scene, and a way to draw it now.
  window.btfPreview = { scene: s, render: () => preview.render(), defaults: DEFAULT_SCENE, preview };

  let modelBytes = null;
  async function load() {
    try {
      status.textContent = "Loading the model…";
      canvas.dataset.ready = "false";
      modelBytes ??= await fetchBytes(`/v1/jobs/${id}/model`, (done, total) => (status.textContent = `Loading the model: ${fmt.bytes(done)} of ${fmt.bytes(total)}`));
      const shader = await api("GET", `/v1/jobs/${id}/shader${filter ? `?filter=${filter}` : ""}`);
      preview.load(modelBytes, shader);
      preview.render();
      canvas.dataset.ready = "true";
      canvas.dataset.filter = shader.filter;
      const m = preview.model.header;
      status.textContent = `J = ${shader.lobes} live lobes, K = ${m.modes} (${m.reparam}), ${m.levels.length} levels from ${m.levels[0].width}×${m.levels[0].height}, filtered by ${shader.filter}; ${fmt.bytes(preview.textureBytes)} of textures.`;
    } catch (e) {
      fill(status, notice(`The preview failed: ${e.message}`));
      canvas.dataset.ready = "failed";
    }
  }
  load();
}

// ---- a new fit ----
async function showNewFit() {
  const [options, datasets] = await Promise.all([api("GET", "/v1/fit-options"), allPages("/v1/datasets", "datasets")]);
  let dataset = null;
  const fileInput = h("input", { type: "file", id: "dataset-file", accept: ".zip,.btf,application/zip" });
  const uploadBar = h("progress", { id: "upload-progress", max: 1, value: 0, hidden: true });
  const uploadText = h("span", { id: "upload-status", class: "muted" });
  const chosen = h("p", { id: "chosen-dataset" });
  const drop = h("div", { id: "drop-zone", class: "drop-zone" },
    h("p", {}, "Drop a dataset here (a .zip of a Bonn folder or of a folder with a manifest, or a UBO2014 .btf file), or ", h("label", { class: "link" }, "choose one", fileInput), "."),
    uploadBar, uploadText);
  const picker = h("select", { id: "dataset-select" }, h("option", { value: "" }, "— or one uploaded before —"),
    datasets.slice().reverse().map((d) => h("option", { value: d.id }, `${d.name ?? d.id.slice(0, 12)} (${d.width}×${d.height}, ${d.samples} samples)`)));

  const choose = (d) => {
    dataset = d;
    fill(chosen, d ? h("span", {}, "Dataset: ", h("strong", {}, d.name ?? d.id), ` — ${d.width}×${d.height} texels, ${d.lights}×${d.views} directions, ${d.samples} samples, ${fmt.bytes(d.bytes)}`) : "");
    submit.disabled = !d;
  };
  picker.addEventListener("change", () => choose(datasets.find((d) => d.id === picker.value) ?? null));

  async function upload(file) {
    if (!file) return;
    uploadBar.hidden = false;
    uploadBar.value = 0;
    uploadText.textContent = `Uploading ${file.name}…`;
    try {
      const d = await uploadDataset(file, (done, total) => {
        uploadBar.value = done / total;
        uploadText.textContent = `Uploading ${file.name}: ${fmt.bytes(done)} of ${fmt.bytes(total)}`;
      });
      uploadBar.value = 1;
      uploadText.textContent = `Uploaded ${file.name}.`;
      choose(d);
    } catch (e) {
      fill(uploadText, notice(`The upload failed: ${e.message}`));
    }
  }
  fileInput.addEventListener("change", () => upload(fileInput.files[0]));
  drop.addEventListener("dragover", (e) => {
    e.preventDefault();
    drop.classList.add("over");
  });
  drop.addEventListener("dragleave", () => drop.classList.remove("over"));
  drop.addEventListener("drop", (e) => {
    e.preventDefault();
    drop.classList.remove("over");
    upload(e.dataTransfer.files[0]);
  });

  // The form, generated from the server's option table: the same ranges and help as btf-fit --help.
  const fields = options.options.map((o) => {
    let input;
    if (o.kind === "integer" || o.kind === "number") {
      input = h("input", { type: "number", name: o.key, id: `option-${o.key}`, placeholder: o.default, step: o.kind === "integer" ? 1 : "any",
        min: o.min_open ? null : o.min, max: o.max === null || o.max_open ? null : o.max });
    } else {
      const choices = o.kind === "boolean" ? ["true", "false"] : o.choices;
      input = h("select", { name: o.key, id: `option-${o.key}` }, h("option", { value: "" }, `default (${o.default})`), choices.map((c) => h("option", { value: c }, c)));
    }
    return { option: o, input, row: h("div", { class: "option" }, h("label", { for: input.id }, h("code", {}, o.key)), input, h("small", {}, o.help_text)) };
  });
  const error = h("p", { id: "submit-error", class: "error", role: "alert", hidden: true });
  const submit = h("button", { id: "submit-fit", type: "submit", disabled: true }, "Start the fit");
  const form = h("form", { id: "fit-form", novalidate: true }, h("h2", {}, "Options"), h("p", { class: "muted" }, "Empty fields keep the default."),
    h("div", { class: "options" }, fields.map((f) => f.row)), submit, error);
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    error.hidden = true;
    const values = {};
    for (const { option, input } of fields) {
      const text = input.value.trim();
      if (!text) continue;
      if (option.kind === "integer" || option.kind === "number") {
        const n = Number(text);
        if (!isFinite(n) || (option.kind === "integer" && !Number.isInteger(n))) {
          error.textContent = `${option.key} must be ${option.requirement}, got "${text}"`;
          error.hidden = false;
          input.focus();
          return;
        }
        values[option.key] = n;
      } else values[option.key] = option.kind === "boolean" ? text === "true" : text;
    }
    submit.disabled = true;
    try {
      const job = await api("POST", "/v1/jobs", { dataset: dataset.id, options: values });
      location.hash = `#/jobs/${job.id}`;
    } catch (e) {
      error.textContent = e.message;
      error.hidden = false;
      submit.disabled = false;
    }
  });
  fill(main, h("h1", {}, "New fit"), h("h2", {}, "Dataset"), drop, h("p", {}, picker), chosen, form);
}

// ---- the page ----
async function route() {
  for (const cleanup of cleanups) cleanup();
  cleanups = [];
  const hash = location.hash || "#/";
  document.querySelectorAll("nav a").forEach((a) => a.classList.toggle("active", a.getAttribute("href") === hash));
  try {
    const job = hash.match(/^#\/jobs\/([0-9a-f]+)$/);
    if (job) await showJob(job[1]);
    else if (hash === "#/new") await showNewFit();
    else await showJobs();
  } catch (e) {
    if (!(e instanceof ApiError && e.status === 401)) fill(main, notice(`Something went wrong: ${e.message}`));
  }
}

document.getElementById("sign-out").addEventListener("click", () => signOut());
startSession().then(() => {
  document.getElementById("session-info").textContent = `signed in until ${fmt.time(sessionExpiry())}`;
  window.addEventListener("hashchange", route);
  route();
});
