// The prompt lab: builds a hint request from the form and shows what the server makes of it.
// Everything shown comes from the server's JSON routes; text is always set as text, never
// parsed as HTML, and the SVG (escaped by the server) is parsed as XML.
"use strict";

const $ = (id) => document.getElementById(id);
const KEY_STORE = "hintrl-lab-key";
const OPTION_CORE = ["encoding", "prompting", "abstraction"];
const MAX_BARS = 12;
let domains = new Map();

class LabError extends Error {
  constructor(status, detail) {
    super(detail.message || `HTTP ${status}`);
    this.status = status;
    this.param = detail.param || null;
  }
}

function headers() {
  const h = { "content-type": "application/json" };
  const key = $("api-key").value.trim();
  // The server's key check: the same bearer header every other client sends.
  if (key) h.authorization = `Bearer ${key}`;
  return h;
}

async function call(method, path, body) {
  const response = await fetch(path, {
    method,
    headers: headers(),
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  const type = response.headers.get("content-type") || "";
  const payload = type.includes("json") ? await response.json() : await response.text();
  if (!response.ok) {
    const detail = payload && payload.error ? payload.error : { message: String(payload) };
    throw new LabError(response.status, detail);
  }
  return payload;
}

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [name, value] of Object.entries(attrs)) {
    if (name === "class") node.className = value;
    else node.setAttribute(name, value);
  }
  for (const child of children) {
    node.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return node;
}

function showError(error) {
  const box = $("error");
  if (!error) {
    box.hidden = true;
    box.textContent = "";
    return;
  }
  let text = error.message;
  if (error.param) text += `\n(field: ${error.param})`;
  if (error.status === 401) text += "\nType the server's API key at the top right.";
  box.textContent = text;
  box.hidden = false;
}

// --- the form ------------------------------------------------------------------------------

async function loadDomains() {
  const body = await call("GET", "/ui/domains");
  domains = new Map(body.domains.map((d) => [d.name, d]));
  const select = $("domain");
  const previous = select.value;
  select.replaceChildren(...body.domains.map((d) => el("option", { value: d.name }, d.name)));
  if (domains.has(previous)) select.value = previous;
  selectDomain();
}

function currentDomain() {
  return domains.get($("domain").value);
}

function selectDomain() {
  const domain = currentDomain();
  if (!domain) return;
  const fieldset = $("options");
  fieldset.replaceChildren(el("legend", {}, "Options"));
  const vary = $("vary");
  vary.replaceChildren();
  // The thesis's three first, then the domain's own, in the order the domain declares them.
  const ordered = [
    ...OPTION_CORE.map((n) => domain.options.find((o) => o.name === n)).filter(Boolean),
    ...domain.options.filter((o) => !OPTION_CORE.includes(o.name)),
  ];
  for (const option of ordered) {
    const select = el("select", { id: `option-${option.name}`, "data-option": option.name });
    for (const choice of option.choices) {
      select.append(el("option", { value: JSON.stringify(choice) }, String(choice)));
    }
    select.value = JSON.stringify(option.default);
    const label = el("label", {}, `${option.name} `, select);
    if (option.description) label.title = option.description;
    fieldset.append(label);
    if (option.choices.length > 1) {
      vary.append(el("option", { value: option.name }, `every ${option.name}`));
    }
  }
  clearResults();
  loadExample();
}

// JSON with arrays of plain values (a cell, a board row) on one line, and arrays of those (a
// Minigrid column) too: a 7×7 view reads as 7 lines instead of 200.
function compactJson(value, indent = "") {
  const plain = (v) => v === null || typeof v !== "object";
  const inner = indent + " ";
  if (Array.isArray(value)) {
    if (value.every((v) => plain(v) || (Array.isArray(v) && v.every(plain)))) {
      return JSON.stringify(value);
    }
    const items = value.map((v) => inner + compactJson(v, inner));
    return `[\n${items.join(",\n")}\n${indent}]`;
  }
  if (!plain(value) && Object.keys(value).length) {
    const items = Object.entries(value).map(
      ([k, v]) => `${inner}${JSON.stringify(k)}: ${compactJson(v, inner)}`);
    return `{\n${items.join(",\n")}\n${indent}}`;
  }
  return JSON.stringify(value);
}

function loadExample() {
  const example = currentDomain().example;
  $("state").value = compactJson(example.state);
  $("goal").value = example.goal || "";
  $("history").value = (example.history || []).join(", ");
  for (const [name, value] of Object.entries(example.options || {})) {
    const select = $(`option-${name}`);
    if (select) select.value = JSON.stringify(value);
  }
}

function formOptions() {
  const options = {};
  for (const select of $("options").querySelectorAll("select[data-option]")) {
    options[select.dataset.option] = JSON.parse(select.value);
  }
  return options;
}

function buildRequest(optionOverrides = {}) {
  let state;
  try {
    state = JSON.parse($("state").value);
  } catch (error) {
    throw new LabError(422, { message: `the state is not JSON: ${error.message}`, param: "state" });
  }
  const history = $("history").value.split(",").map((a) => a.trim()).filter(Boolean);
  const request = {
    domain: $("domain").value,
    state,
    goal: $("goal").value,
    history,
    options: { ...formOptions(), ...optionOverrides },
  };
  const deadline = Number.parseInt($("deadline").value, 10);
  if (Number.isFinite(deadline)) request.deadline_ms = deadline;
  return request;
}

// --- what the server answers ---------------------------------------------------------------

// The picture as a node, ready to show; a domain without a renderer gets a note instead.
async function statePicture(request) {
  if (!currentDomain().picture) {
    return el("p", { class: "muted" }, "No picture for this domain yet.");
  }
  const text = await call("POST", "/ui/state.svg", request);
  const parsed = new DOMParser().parseFromString(text, "image/svg+xml");
  if (parsed.querySelector("parsererror")) throw new Error("the server's SVG did not parse");
  return document.importNode(parsed.documentElement, true);
}

// Back to the empty panels: nothing shown may belong to another request than the form's.
function clearResults() {
  $("svg").replaceChildren(el("p", { class: "muted" }, "Ask to draw the state."));
  $("prompt-meta").replaceChildren();
  $("prompt").replaceChildren();
  $("answer").replaceChildren(el("p", { class: "muted" }, "No answer yet."));
  $("compare-results").hidden = true;
  $("cards").replaceChildren();
}

function promptMeta(prompt) {
  const rows = [
    ["tokens", prompt.prompt_tokens ?? "— (this backend has no tokenizer)"],
    ["characters", `${prompt.prompt.length} (prefix ${prompt.prefix_chars})`],
    ["cache key", el("code", {}, prompt.cache_key)],
    ["template", prompt.template_version],
    ["model", prompt.model_id],
    ["allowed", prompt.allowed_answers.join(", ")],
  ];
  const counted = { allowed: `allowed (${prompt.allowed_answers.length})` };
  return rows.flatMap(([name, value]) => [
    el("dt", {}, counted[name] || name),
    el("dd", { "data-meta": name }, value),
  ]);
}

function promptText(prompt) {
  return [
    el("span", { class: "prefix", title: "static prefix" }, prompt.prompt.slice(0, prompt.prefix_chars)),
    el("span", { class: "suffix", title: "suffix" }, prompt.prompt.slice(prompt.prefix_chars)),
  ];
}

function bars(hint, actions) {
  const chart = el("div", { class: "bars", role: "list" });
  const dist = hint.distribution;
  // Ordered as the domain numbers its actions; a backend scores only the allowed ones. With
  // many (a negotiation's proposals), the largest only, largest first.
  let names = dist ? actions.filter((a) => a in dist) : [];
  let rest = [];
  if (names.length > MAX_BARS) {
    const ranked = [...names].sort((a, b) => dist[b] - dist[a]);
    names = ranked.slice(0, MAX_BARS);
    rest = ranked.slice(MAX_BARS);
  }
  for (const name of names) {
    const p = dist[name];
    const chosen = name === hint.action_name ? " chosen" : "";
    const fill = el("div", { class: "fill" });
    fill.style.width = `${Math.max(0, Math.min(1, p)) * 100}%`;
    chart.append(
      el("span", { class: `label${chosen}`, role: "listitem" }, name),
      el("div", { class: `track${chosen}` }, fill),
      el("span", { class: "value" }, `${(p * 100).toFixed(1)}%`),
    );
  }
  if (!names.length) {
    return el("p", { class: "muted no-distribution" },
      "No distribution: this backend answers with one action only.");
  }
  if (!rest.length) return chart;
  const share = rest.reduce((total, name) => total + dist[name], 0);
  return el("div", {}, chart, el("p", { class: "muted more-bars" },
    `… and ${rest.length} more, ${(share * 100).toFixed(1)}% in all`));
}

function answerView(hint, actions, roundTripMs) {
  const action = hint.available
    ? el("div", { class: "action" }, hint.action_name)
    : el("div", { class: "action none" }, `no hint (${hint.reason})`);
  const meta = el("dl", { class: "meta" },
    el("dt", {}, "action"), el("dd", {}, hint.action === null ? "—" : `${hint.action}`),
    el("dt", {}, "confidence"),
    el("dd", {}, hint.confidence == null ? "—" : `${(hint.confidence * 100).toFixed(1)}%`),
    el("dt", {}, "source"), el("dd", { class: "source" }, hint.source),
    el("dt", {}, "latency"),
    el("dd", {}, `${hint.latency_ms.toFixed(1)} ms on the server, ${roundTripMs.toFixed(0)} ms round trip`),
  );
  return [action, bars(hint, actions), meta];
}

async function askHint(request) {
  const started = performance.now();
  const hint = await call("POST", "/v1/hint", request);
  return { hint, roundTripMs: performance.now() - started };
}

async function busy(work) {
  const buttons = document.querySelectorAll("button");
  buttons.forEach((b) => { b.disabled = true; });
  document.body.dataset.busy = "true";
  showError(null);
  try {
    await work();
  } catch (error) {
    showError(error);
  } finally {
    buttons.forEach((b) => { b.disabled = false; });
    document.body.dataset.busy = "false";
  }
}

async function ask() {
  const request = buildRequest();
  const actions = currentDomain().actions;
  clearResults();
  const [picture, prompt, answer] = await Promise.all([
    statePicture(request),
    call("POST", "/v1/prompt", request),
    askHint(request),
  ]);
  $("svg").replaceChildren(picture);
  $("prompt-meta").replaceChildren(...promptMeta(prompt));
  $("prompt").replaceChildren(...promptText(prompt));
  $("answer").replaceChildren(...answerView(answer.hint, actions, answer.roundTripMs));
}

async function compare() {
  const name = $("vary").value;
  const option = currentDomain().options.find((o) => o.name === name);
  const actions = currentDomain().actions;
  const picture = await statePicture(buildRequest());
  $("svg").replaceChildren(picture);
  $("compare-title").textContent = `Compare: every ${name}, the same state`;
  const cards = await Promise.all(option.choices.map(async (choice) => {
    const request = buildRequest({ [name]: choice });
    const card = el("article", { class: "card", "data-choice": String(choice) },
      el("h3", {}, `${name} = ${choice}`));
    try {
      const [prompt, answer] = await Promise.all([
        call("POST", "/v1/prompt", request),
        askHint(request),
      ]);
      const tokens = prompt.prompt_tokens ?? "—";
      card.append(
        ...answerView(answer.hint, actions, answer.roundTripMs),
        el("details", {},
          el("summary", {}, `prompt: ${tokens} tokens, ${prompt.prompt.length} characters`),
          el("pre", { class: "prompt" }, ...promptText(prompt))),
      );
    } catch (error) {
      card.append(el("p", { class: "error" }, error.message));
    }
    return card;
  }));
  $("cards").replaceChildren(...cards);
  $("compare-results").hidden = false;
}

// The first domain's example, asked at once: opening the page shows a state drawn,
// prompted and answered.
async function loadAndAsk() {
  await loadDomains();
  await ask();
}

function start() {
  $("api-key").value = sessionStorage.getItem(KEY_STORE) || "";
  $("api-key").addEventListener("change", () => {
    sessionStorage.setItem(KEY_STORE, $("api-key").value.trim());
    busy(loadAndAsk);
  });
  $("domain").addEventListener("change", selectDomain);
  $("load-example").addEventListener("click", loadExample);
  $("input").addEventListener("submit", (event) => {
    event.preventDefault();
    busy(ask);
  });
  $("compare").addEventListener("click", () => busy(compare));
  busy(loadAndAsk);
}

document.addEventListener("DOMContentLoaded", start);
