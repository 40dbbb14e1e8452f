// The station's page: it draws the state armcli streams and sends back what the participant does. It runs
// no simulation of its own. Keys go as keydown/keyup with their events' times (auto-repeats dropped, so a
// hold is exact), gamepads through the Gamepad API, and Space/Esc as screen actions. Each message is stamped
// with the page's clock (page_ms, performance.now() time): an input with when it happened (the event's own
// timeStamp, the gamepad's timestamp), so that armcli applies it at the tick it happened at.
import { Scene } from "./scene.js";
import { Webcam } from "./webcam.js";

const el = id => document.getElementById(id);
const scene = new Scene(el("view"));
const observer = location.pathname.endsWith("/observe/");  // the experimenter's read-only copy
const socket = new WebSocket(location.href.replace(/^http/, "ws").replace(/\/?(\?.*)?$/, "/ws"));
const station = { block: null, interface: null, trials: 0, speed: 1, running: false, paused: false,
  last: null, received: 0, view: [0, 0.5, 2.0], localView: [0.0, 0.5, 2.0], frames: 0, closed: false };
window.armcliStation = station;  // for tests and the experimenter's console: read-only in spirit
const webcam = new Webcam(el("camera"), message => send(message));
station.webcam = webcam;

function send(message) {
  if (!observer && socket.readyState === WebSocket.OPEN) {
    socket.send(JSON.stringify({ page_ms: performance.now(), ...message }));
  }
}

function screen(title, message) {
  el("title").textContent = title;
  el("message").textContent = message;
  el("screen").classList.toggle("shown", Boolean(title));
}

const BLOCK_NAMES = { practice: "Practice", timed: "Timed trials" };

socket.addEventListener("message", event => {
  const m = JSON.parse(event.data);
  if (m.type === "scene") {
    Object.assign(station, { block: m.block, interface: m.interface, trials: m.trials, speed: m.speed || 1,
      running: false, paused: false, last: null, microphone: Boolean(m.microphone) });
    scene.setScene(m);
    if (m.webcam && !observer) webcam.start();  // started by the calibration already, unless a test skips it
    el("camera").classList.remove("shown");
    el("legend").textContent = m.legend.join("\n");
    el("block").textContent = (observer ? "Observing: " : "") + (BLOCK_NAMES[m.block] || m.block);
    el("trial").textContent = "";
    el("clock").textContent = "";
    const what = m.block === "practice"
      ? `${m.trials} practice trial(s) to learn the ${m.interface} interface: they are not timed for the study.`
      : `${m.trials} timed trial(s) with the ${m.interface} interface: ` +
        (m.task === 1 ? "reach each object and grab it." : "grab each object and drop it in the bin.");
    screen(m.block === "practice" ? "Practice" : "Timed trials", `${what} Press Space to start.`);
  } else if (m.type === "state") {
    if (!station.running) { station.running = true; screen("", ""); }
    station.last = m;
    station.received = performance.now();
    if (m.echo !== undefined) send({ type: "measured", what: "round_trip", ms: station.received - m.echo });
    if (m.camera) station.view = m.camera;
    el("trial").textContent = `trial ${m.trial} of ${station.trials}`;
    el("clock").textContent = `${m.clock.toFixed(1)} s`;
    scene.setState(m, m.camera || station.localView);
    station.dirty = true;
  } else if (m.type === "pong") {
    send({ type: "measured", what: "transport", ms: performance.now() - m.page_ms });
  } else if (m.type === "paused") {
    station.paused = true;
    screen("Paused", "Press Space to go on, or Esc again to end the session (the trials done so far are kept).");
  } else if (m.type === "resumed") {
    station.paused = false;
    screen("", "");
  } else if (m.type === "block_done") {
    station.running = false;
    if (m.ended === "escape") screen("Session ended", `${m.trials} trial(s) kept. Please tell the experimenter.`);
    else if (m.block === "practice") screen("Practice done", "Press Space to start the timed trials.");
    else screen("Done", `${m.trials} trial(s). Thank you! Please tell the experimenter.`);
  } else if (m.type === "questionnaire") {
    showQuestionnaire(m);
  } else if (m.type === "questionnaire_problems") {
    for (const [key, problem] of m.problems) {
      const item = document.querySelector(`[data-key='${JSON.stringify(key)}']`);
      if (item) item.classList.add("wrong");
    }
    el("q-problem").textContent = `${m.problems.length} answer(s) to check: ${m.problems[0][1]}.`;
  } else if (m.type === "questionnaire_done") {
    el("questionnaire").hidden = true;
    screen("Thank you", "Your answers are saved. Please tell the experimenter.");
  } else if (m.type === "mapping") {
    el("mapping").hidden = false;
    screen("", "");
    el("m-prompt").textContent = m.prompt;
    el("m-problem").textContent = m.problem || "";
    el("m-assigned").textContent = m.assigned;
  } else if (m.type === "calibration") {
    el("camera").classList.add("shown");  // the participant sees the camera's picture while calibrating
    if (!observer) webcam.start();
    screen("Reach calibration", `Hold your hand up in front of the camera. Press Space, then for ${m.seconds} s ` +
      "move your hand slowly through all the space you can comfortably reach: left and right, up and down, " +
      "toward the screen and back.");
  } else if (m.type === "calibrating") {
    const end = performance.now() + 1000 * m.seconds;
    const tick = () => {
      const left = Math.ceil((end - performance.now()) / 1000);
      if (left > 0 && el("title").textContent === "Reaching") {
        el("message").textContent = `Keep moving your hand through your whole reach: ${left} s`;
        setTimeout(tick, 200);
      }
    };
    screen("Reaching", "");
    tick();
  } else if (m.type === "calibration_problem") {
    screen("Reach calibration", `${m.why}. Press Space to try again.`);
  } else if (m.type === "calibration_done") {
    el("camera").classList.remove("shown");
    screen("Calibrated", "Thank you: the grid now fits your reach.");
  } else if (m.type === "enrollment") {
    station.microphone = true;  // Space starts it
    screen("Your voice", `armcli will learn how you say the commands: ${m.prompts} words, one at a time. ` +
      "Press Space, then say each word shown once, clearly, as you would to the arm.");
  } else if (m.type === "say") {
    screen(`Say: ${m.word}`, `Word ${m.n} of ${m.of}.`);
  } else if (m.type === "heard_you") {
    screen(`Say: ${m.word}`, `Word ${m.n} of ${m.of}: heard. Press Space if you said "${m.word}", or ` +
      "Backspace to say it again.");
  } else if (m.type === "enrollment_done") {
    station.microphone = false;
    screen("Thank you", "armcli has learnt your voice.");
  } else if (m.type === "microphone_off") {
    stopMicrophone();
  } else if (m.type === "closed") {
    station.closed = true;
    webcam.stop();
  }
});
socket.addEventListener("open", () => {
  screen("Waiting", "The experimenter is about to start the session.");
  for (let i = 0; i < 5; i++) setTimeout(() => send({ type: "ping" }), 20 * i);  // armcli learns this clock
});
socket.addEventListener("close", () => {
  station.closed = true;
  if (!el("screen").classList.contains("shown")) screen("Disconnected", "The station has ended.");
});

// The questionnaires about an interface: NASA-TLX as 21-point sliders (0-100 in steps of 5), SUS and the
// TLX pairs as choices, the demographics; armcli checks every answer and asks again for any that fail.
function showQuestionnaire(m) {
  el("q-title").textContent = `About the ${m.interface} interface`;
  const holder = el("q-items");
  holder.textContent = "";
  el("q-problem").textContent = "";
  m.items.forEach((item, n) => {
    const box = document.createElement("div");
    box.className = "item";
    box.dataset.key = JSON.stringify(item.key);
    const text = document.createElement("div");
    text.className = "text";
    text.textContent = `${n + 1}. ${item.text}`;
    box.append(text);
    const name = `q${n}`;
    if (item.kind === "slider") {
      const input = Object.assign(document.createElement("input"),
        { type: "range", min: item.low, max: item.high, step: item.step, value: 50, name });
      input.dataset.touched = "";
      input.addEventListener("input", () => { input.dataset.touched = "1"; });
      const ends = document.createElement("div");
      ends.className = "ends";
      for (const end of item.ends) ends.append(Object.assign(document.createElement("span"), { textContent: end }));
      box.append(input, ends);
    } else if (item.kind === "choice") {
      item.options.forEach((option, i) => {
        const label = document.createElement("label");
        const radio = Object.assign(document.createElement("input"), { type: "radio", name, value: option });
        label.append(radio, " " + (item.labels ? item.labels[i] : option));
        box.append(label);
      });
      if (item.ends) {
        const ends = document.createElement("div");
        ends.className = "ends";
        ends.textContent = `1 = ${item.ends[0]}, 5 = ${item.ends[1]}`;
        box.append(ends);
      }
    } else {
      box.append(Object.assign(document.createElement("input"), { type: "text", name, maxLength: 100 }));
    }
    holder.append(box);
  });
  el("questionnaire").hidden = false;
  screen("", "");
}

el("questionnaire").addEventListener("submit", event => {
  event.preventDefault();
  const answers = [];
  document.querySelectorAll("#q-items .item").forEach((box, n) => {
    box.classList.remove("wrong");
    const key = JSON.parse(box.dataset.key);
    const field = box.querySelector(`[name=q${n}]:checked`) || box.querySelector(`input[type=range][name=q${n}]`)
      || box.querySelector(`input[type=text][name=q${n}]`);
    answers.push([key, field ? field.value : ""]);
  });
  send({ type: "answers", answers });
});

// Keys: Space and Esc work the screens; every other key goes to the interface (its settings say which
// keys do what). Without the keyboard interface's camera, the arrows turn this page's view.
window.addEventListener("keydown", event => {
  if (!el("questionnaire").hidden) return;  // typing in the form is not driving the arm
  if (event.key === " " || event.key === "Escape") {
    event.preventDefault();
    if (event.key === " " && station.microphone) startMicrophone();  // Space is the gesture audio may start on
    if (!event.repeat) send({ type: event.key === " " ? "space" : "escape", page_ms: event.timeStamp });
    return;
  }
  if (event.key.startsWith("Arrow") || event.key.startsWith("Page")) event.preventDefault();
  if (event.repeat) return;
  if (station.interface !== "keyboard") turnLocalView(event.key);
  send({ type: "keydown", key: event.key, page_ms: event.timeStamp });
});
window.addEventListener("keyup", event => {
  if (!el("questionnaire").hidden || event.key === " " || event.key === "Escape") return;
  send({ type: "keyup", key: event.key, page_ms: event.timeStamp });
});

function turnLocalView(key) {
  const v = station.localView;
  if (key === "ArrowLeft") v[0] += 0.15;
  else if (key === "ArrowRight") v[0] -= 0.15;
  else if (key === "ArrowUp") v[1] = Math.min(1.4, v[1] + 0.1);
  else if (key === "ArrowDown") v[1] = Math.max(0.05, v[1] - 0.1);
  else if (key === "PageUp") v[2] = Math.max(0.6, v[2] - 0.2);
  else if (key === "PageDown") v[2] = Math.min(5, v[2] + 0.2);
}

// Gamepads: the first pad's axes and buttons (all of them: the joystick settings say which are armcli's, and
// the mapping page shows them live), sent when they change (polled every 4 ms: a frame may be
// late, and a button's press must not wait for it), stamped with the pad's own time of its last change
// when it gives one, else with the poll's.
let lastPad = "";
function pollPad() {
  const pads = navigator.getGamepads ? navigator.getGamepads() : [];
  const pad = pads && Array.from(pads).find(p => p);
  if (pad) {
    const axes = Array.from(pad.axes).slice(0, 16).map(a => Math.round(a * 1000) / 1000);
    const buttons = Array.from(pad.buttons).slice(0, 32).map(b => Boolean(b.pressed));
    const key = JSON.stringify([axes, buttons]);
    if (!el("mapping").hidden) showPad(axes, buttons);
    if (key !== lastPad) {
      lastPad = key;
      const stamp = pad.timestamp > 0 && pad.timestamp <= performance.now() ? pad.timestamp : performance.now();
      send({ type: "gamepad", axes, buttons, page_ms: stamp });
    }
  }
}
setInterval(pollPad, 4);

// The mapping page's live view: every axis's value and every button, the ones pushed or pressed marked.
function showPad(axes, buttons) {
  const table = el("m-live");
  table.textContent = "";
  const row = (name, cells) => {
    const tr = document.createElement("tr");
    tr.append(Object.assign(document.createElement("th"), { textContent: name }));
    for (const [text, on] of cells) {
      const td = Object.assign(document.createElement("td"), { textContent: text });
      if (on) td.className = "on";
      tr.append(td);
    }
    table.append(tr);
  };
  row("axes", axes.map((a, i) => [`${i}: ${a.toFixed(2)}`, Math.abs(a) > 0.5]));
  row("buttons", buttons.map((b, i) => [`${i}`, b]));
}

// The microphone (the depth interface's spoken commands): 16 kHz mono, sent in chunks of 1024 samples as
// binary messages (a float64 page_ms when the chunk ended, then int16 samples); armcli's recogniser hears
// them and keeps the audio beside the recording. No echo cancelling or gain: the recogniser wants the voice.
let mic = null;
async function startMicrophone() {
  if (mic || observer) return;
  mic = {};
  try {
    const stream = await navigator.mediaDevices.getUserMedia({ audio: { channelCount: 1, echoCancellation: false,
      noiseSuppression: false, autoGainControl: false } });
    if (mic.cancelled) {  // the block ended while the browser was asking for the microphone
      stream.getTracks().forEach(track => track.stop());
      mic = null;
      return;
    }
    const context = new AudioContext({ sampleRate: 16000 });
    const node = context.createScriptProcessor(1024, 1, 1);
    node.onaudioprocess = e => {
      const input = e.inputBuffer.getChannelData(0);
      const out = new ArrayBuffer(8 + 2 * input.length);
      new DataView(out).setFloat64(0, performance.now(), true);
      const pcm = new Int16Array(out, 8);
      for (let i = 0; i < input.length; i++) pcm[i] = Math.max(-32768, Math.min(32767, Math.round(input[i] * 32767)));
      if (socket.readyState === WebSocket.OPEN) socket.send(out);
    };
    context.createMediaStreamSource(stream).connect(node);
    node.connect(context.destination);  // a script processor runs only while connected (it outputs silence)
    Object.assign(mic, { stream, context, node });
  } catch (err) {
    mic = null;
    send({ type: "microphone_failed", why: String(err).slice(0, 200) });
  }
}
function stopMicrophone() {
  if (mic && !mic.context) mic.cancelled = true;  // still opening: it closes itself once open
  if (!mic || !mic.context) return;
  mic.node.disconnect();
  mic.stream.getTracks().forEach(track => track.stop());
  mic.context.close();
  mic = null;
}

// Timing the station can report: a round-trip probe (page -> server -> page with the next state) four times a
// second, and the frames drawn each second, while a block runs.
setInterval(() => { if (station.running) send({ type: "ping", page_ms: performance.now() }); }, 250);
let counted = 0;
setInterval(() => {
  if (station.running) send({ type: "measured", what: "frames", fps: station.frames - counted });
  counted = station.frames;
}, 1000);

// The depth interface's hand positions come from a RealSense on the server, from this page's webcam
// (webcam.js), or are given here (the camera frame, m, and when the frame was taken on this page's clock).
station.hand = (x, y, z, stamp) => send({ type: "hand", x, y, z, page_ms: stamp ?? performance.now() });
station.gesture = (name, stamp) => send({ type: "gesture", name, page_ms: stamp ?? performance.now() });

// A frame is drawn only when there is something new to show: software rendering takes a core, and a page
// busy drawing the same picture again answers its inputs late.
function frame() {
  if (station.dirty || !station.last) {
    station.dirty = false;
    station.frames += 1;
    if (!station.last) scene.setView(station.localView);
    scene.draw();
  }
  requestAnimationFrame(frame);
}
requestAnimationFrame(frame);
