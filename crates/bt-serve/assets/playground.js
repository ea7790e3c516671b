// The mmbt playground: asks the server for a tree (POST /v1/bt, streamed as it is generated), then draws and checks it with
// the model-free endpoints (POST /v1/lint, POST /v1/dryrun). Query parameters prefill the form;
// `run=1` submits it, `stream=0` asks for the plan in one piece. <body data-state> is idle, busy, done or error, for scripted browsers.
"use strict";

const $ = (id) => document.getElementById(id);
const FIELDS = ["task", "instruction", "actions", "conditions", "objects", "samples", "max_tokens", "xml"];
let tasks = [];

// Sends one request; a network failure throws with the path.
async function send(method, path, body) {
  try {
    return await fetch(path, {
      method,
      headers: body === undefined ? {} : { "Content-Type": "application/json" },
      body: body === undefined ? undefined : JSON.stringify(body),
    });
  } catch (e) {
    throw new Error(`cannot reach the server (${path}): ${e.message}`);
  }
}

// The Error for a failed answer, with the server's message when it sent its JSON error.
function failure(method, path, status, text) {
  let value = null;
  try {
    value = JSON.parse(text);
  } catch (_) {
    // Not JSON: the start of the text stands for the message.
  }
  const error = value && value.error;
  const message = error ? error.message + (error.param ? ` (field \`${error.param}\`)` : "") : text.slice(0, 300);
  return new Error(`${method} ${path} failed with ${status}: ${message}`);
}

// One request; a non-2xx answer throws with the server's error message.
async function api(method, path, body) {
  const response = await send(method, path, body);
  const text = await response.text();
  let value = null;
  try {
    value = JSON.parse(text);
  } catch (_) {
    // A 2xx that is not JSON is an error too.
  }
  if (!response.ok || value === null) throw failure(method, path, response.status, text);
  return value;
}

// POST /v1/bt with `stream: true`: calls onEvent(name, data) for each server-sent `started`,
// `token` and `verified` event and returns the plan of the final `result` event; a refused
// request or an `error` event throws with the server's message.
async function streamPlan(body, onEvent) {
  const response = await send("POST", "/v1/bt", { ...body, stream: true });
  if (!response.ok) throw failure("POST", "/v1/bt", response.status, await response.text());
  const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
  let buffer = "";
  for (;;) {
    const { value, done } = await reader.read();
    if (done) break;
    buffer += value.replace(/\r\n?/g, "\n");
    let end;
    while ((end = buffer.indexOf("\n\n")) >= 0) {
      const frame = buffer.slice(0, end);
      buffer = buffer.slice(end + 2);
      let name = "message";
      const data = [];
      for (const line of frame.split("\n")) {
        if (line.startsWith("event:")) name = line.slice(6).trim();
        else if (line.startsWith("data:")) data.push(line.slice(5).replace(/^ /, ""));
      }
      if (data.length === 0) continue;
      const payload = JSON.parse(data.join("\n"));
      if (name === "result") return payload;
      if (name === "error") throw failure("POST", "/v1/bt", payload.error.code, data.join("\n"));
      onEvent(name, payload);
    }
  }
  throw new Error("POST /v1/bt: the stream ended without a result");
}

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  for (const child of children) node.append(child);
  return node;
}

const list = (text) => text.split(",").map((s) => s.trim()).filter((s) => s !== "");

function setState(state, message) {
  document.body.dataset.state = state;
  $("status").textContent = message;
}

function showError(e) {
  $("error").hidden = false;
  $("error").textContent = e.message;
  setState("error", "Failed: see the error below.");
}

function clearOutput() {
  $("error").hidden = true;
  for (const id of ["verdict", "answer", "stream", "graph", "diagnostics", "source", "dryrun", "steps"]) $(id).replaceChildren();
}

// The body fields that name the task or the lists.
function listsBody() {
  const task = $("task").value;
  if (task) return { task };
  const actions = list($("actions").value);
  if (actions.length === 0) return {};
  return { actions, conditions: list($("conditions").value), objects: list($("objects").value) };
}

// Runs `work` with the form locked and a ticking status; errors are shown, never swallowed.
async function busy(label, work) {
  clearOutput();
  const started = Date.now();
  setState("busy", `${label}…`);
  const timer = setInterval(() => setState("busy", `${label}… ${Math.round((Date.now() - started) / 1000)} s`), 1000);
  document.querySelectorAll("button").forEach((b) => (b.disabled = true));
  try {
    await work();
    setState("done", `Done in ${((Date.now() - started) / 1000).toFixed(1)} s.`);
  } catch (e) {
    showError(e);
  } finally {
    clearInterval(timer);
    document.querySelectorAll("button").forEach((b) => (b.disabled = false));
  }
}

async function generate() {
  const body = listsBody();
  if (!body.task) {
    body.instruction = $("instruction").value;
    body.actions = list($("actions").value);
  }
  body.samples = Number($("samples").value) || 1;
  body.max_tokens = Number($("max_tokens").value) || 768;
  await busy("Generating (each candidate streams in below, then is verified)", async () => {
    // Every candidate as it is generated, with its verdict; the chosen one becomes the answer.
    const stream = $("stream");
    // `stream=0` in the address asks for the plan in one piece (scripted browsers whose virtual
    // clock runs on while a response streams).
    const oneShot = new URLSearchParams(location.search).get("stream") === "0";
    let text = null; // the current candidate's streamed text
    const plan = oneShot ? await api("POST", "/v1/bt", body) : await streamPlan(body, (name, e) => {
      if (name === "started") {
        const header = `— candidate ${e.candidate}${e.repair ? " (repair)" : ""} —\n`;
        stream.append(el("span", { class: "candidate" }, e.candidate > 0 ? `\n${header}` : header));
        text = el("span", { class: "text", "data-candidate": e.candidate });
        stream.append(text);
      } else if (name === "token") {
        text.append(e.text);
      } else if (name === "verified") {
        // At the token cap the grammar takes back the last tokens and closes the answer: show
        // the answer that was judged, not the tokens that streamed.
        if (text.textContent.trim() !== e.raw) {
          text.textContent = e.raw;
          stream.append(el("span", { class: "candidate" }, "\n— the token budget ran out: the grammar closed the answer —"));
        }
        const verdict = `\n— candidate ${e.candidate} ${e.passes ? "passes" : "fails"} —\n`;
        stream.append(el("span", { class: e.passes ? "candidate ok" : "candidate bad" }, verdict));
      }
      stream.scrollTop = stream.scrollHeight;
    });
    const v = plan.verification;
    $("verdict").textContent = `${v.passes ? "Passes" : "Fails"}: ${v.explanation}`;
    $("verdict").className = v.passes ? "ok" : "bad";
    $("answer").textContent = plan.raw;
    const tree = plan.xml || plan.raw;
    $("xml").value = tree;
    await analyse(tree);
  });
}

async function check() {
  await busy("Checking the tree", async () => {
    $("answer").textContent = "(a pasted tree: no model answer)";
    await analyse($("xml").value);
  });
}

// Lints, draws and (with a task) dry-runs `xml`.
async function analyse(xml) {
  const lists = listsBody();
  const [lint, run] = await Promise.all([
    api("POST", "/v1/lint", { xml, ...lists }),
    lists.task ? api("POST", "/v1/dryrun", { xml, task: lists.task }) : Promise.resolve(null),
  ]);
  drawTree(lint);
  showDiagnostics(lint);
  showDryRun(run);
}

function drawTree(lint) {
  const graph = $("graph");
  if (!lint.svg) {
    graph.append(el("p", { class: "bad" }, `No picture: ${lint.picture_error}`));
    return;
  }
  // The server's SVG (bt_core::svg): one <g class=KIND> per box, in the order of `paths`.
  graph.innerHTML = lint.svg;
  graph.querySelectorAll("svg > g").forEach((g, i) => (g.dataset.path = lint.paths[i] || ""));
}

function showDiagnostics(lint) {
  const diagnostics = lint.validation.diagnostics || [];
  const items = diagnostics.map((d) =>
    el(
      "li",
      { class: d.severity },
      el("span", { class: "where" }, `line ${d.line}:${d.column}`),
      " ",
      el("code", {}, d.code),
      ` ${d.severity}: ${d.message}`,
      d.help ? el("span", { class: "help" }, ` — ${d.help}`) : ""
    )
  );
  if (lint.unlisted_objects.length > 0) {
    items.push(el("li", { class: "error" }, `objects that are not in the scene: ${lint.unlisted_objects.join(", ")}`));
  }
  if (items.length === 0) items.push(el("li", { class: "ok" }, "no findings"));
  $("diagnostics").replaceChildren(...items);
  const flags = `XML ${lint.xml_valid ? "well-formed" : "not well-formed"}, BT.CPP ${lint.btcpp_valid ? "loads it" : "rejects it"}, ${lint.conformant ? "conformant" : "not conformant"}`;
  $("diagnostics").prepend(el("li", { class: "summary" }, flags));
  // The source with line numbers; lines with an error or a warning are marked.
  const bad = new Set(diagnostics.filter((d) => d.severity !== "info").map((d) => d.line));
  const lines = lint.xml.split("\n").map((text, i) =>
    el("span", { class: bad.has(i + 1) ? "line marked" : "line" }, el("span", { class: "no" }, String(i + 1).padStart(3)), ` ${text}\n`)
  );
  $("source").replaceChildren(...lines);
}

function showDryRun(run) {
  if (!run) {
    $("dryrun").textContent = "Pick a benchmark task to dry-run the tree in its scene.";
    return;
  }
  const summary = run.loads
    ? `${run.completed ? "Completes" : "Does not complete"} (root ${run.bt_status}); goal ${run.goal_reached ? "reached" : "not reached"}; scene ${run.scene}, ${run.rules} rules.`
    : `The tree cannot be executed: ${run.load_error}`;
  $("dryrun").textContent = summary;
  $("dryrun").className = run.loads && run.completed ? "ok" : "bad";
  const boxes = new Map([...$("graph").querySelectorAll("svg > g")].map((g) => [g.dataset.path, g]));
  const items = run.steps.map((s, i) => {
    const box = boxes.get(s.path);
    if (box) box.classList.add(s.success ? "ran" : "failed");
    const grounded = s.grounded && s.grounded !== s.obj ? ` (${s.grounded})` : "";
    const outcome = s.success ? (s.short_circuit ? "success (goal already holds)" : "success") : `FAILED: ${s.reason || "failed"}`;
    const action = el("code", {}, s.obj ? `${s.action} ${s.obj}` : s.action);
    const item = el("li", { class: s.success ? "ok" : "failed", "data-path": s.path }, action, `${grounded} — ${outcome}`);
    item.title = `step ${i + 1}, node ${s.path}`;
    if (box) {
      item.addEventListener("mouseenter", () => box.classList.add("focus"));
      item.addEventListener("mouseleave", () => box.classList.remove("focus"));
    }
    return item;
  });
  if (items.length === 0) items.push(el("li", {}, "no action ran"));
  $("steps").replaceChildren(...items);
}

// Shows the chosen task's lists; typing is for instructions of your own.
function taskChanged() {
  const task = tasks.find((t) => t.id === $("task").value);
  for (const id of ["instruction", "actions", "conditions", "objects"]) $(id).disabled = Boolean(task);
  if (task) {
    $("instruction").value = `(the benchmark prompt of ${task.activity})`;
    $("actions").value = task.actions.join(", ");
    $("conditions").value = "";
    $("objects").value = task.objects.join(", ");
  } else if ($("instruction").value.startsWith("(the benchmark prompt")) {
    for (const id of ["instruction", "actions", "objects"]) $(id).value = "";
  }
}

async function start() {
  $("generate-form").addEventListener("submit", (e) => (e.preventDefault(), generate()));
  $("check-form").addEventListener("submit", (e) => (e.preventDefault(), check()));
  $("task").addEventListener("change", taskChanged);
  try {
    const [models, list] = await Promise.all([api("GET", "/v1/models"), api("GET", "/v1/tasks")]);
    $("model").textContent = `model: ${models.data.map((m) => m.id).join(", ")}`;
    tasks = list.data;
    for (const t of tasks) $("task").append(el("option", { value: t.id }, `${t.id} (${t.difficulty})`));
  } catch (e) {
    showError(e);
    return;
  }
  const query = new URLSearchParams(location.search);
  for (const name of FIELDS) if (query.has(name)) $(name).value = query.get(name);
  if (query.has("task") && $("task").value !== query.get("task")) {
    const known = tasks.find((t) => t.id === query.get("task") || t.id.startsWith(`${query.get("task")}_`));
    if (!known) return showError(new Error(`unknown task \`${query.get("task")}\` in the address`));
    $("task").value = known.id;
  }
  taskChanged();
  if (query.get("run") === "1") await (query.has("xml") ? check() : generate());
}

start();
