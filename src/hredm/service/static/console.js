// The hredm console: no build step, no dependencies. Talks to the service's REST API and a session WebSocket.
"use strict";

const $ = (id) => document.getElementById(id);
const EMOTIONS = ["anger", "happiness", "neutral", "sadness", "surprise"];
const LEARNERS = { paper_q: "the paper's Q-learning", bayes: "personalised (learns fast)" };
const state = { token: "", user: null, session: null, socket: null, house: null, houseImage: null,
                behaviorNames: {},  // behavior id -> the name a caregiver would use
                robot: null, rewards: [], camera: null, sending: false,
                // the chosen study, the condition running, the questionnaire shown
                study: null, studyRun: null, sheet: null, starting: false };

/** The status line (a live region: written only when what it says changes, not at every event). */
function setStatus(text) { if ($("status").textContent !== text) $("status").textContent = text; }

function behaviorName(id) { return state.behaviorNames[id] ?? id.replaceAll("_", " "); }

/** A new element: properties (``dataset`` merged into its data- attributes), then children (texts stay texts). */
function el(tag, props = {}, ...children) {
  const { dataset = {}, ...rest } = props;
  const node = Object.assign(document.createElement(tag), rest);
  Object.assign(node.dataset, dataset);
  node.append(...children);
  return node;
}

async function api(method, path, body, timeout = 30000, contentType = "application/json") {
  let response;
  const raw = contentType !== "application/json";  // a file (a voice take) goes as it is
  try {
    response = await fetch(path, {
      method, headers: { "Authorization": `Bearer ${state.token}`, "Content-Type": contentType },
      body: body === undefined || raw ? body : JSON.stringify(body), signal: AbortSignal.timeout(timeout),
    });
  } catch (error) {
    throw new Error(error.name === "TimeoutError" ? `no answer from the service in ${timeout / 1000} s` : error.message);
  }
  if (!response.ok) {
    const detail = await response.json().catch(() => ({ detail: response.statusText }));
    throw new Error(`${response.status}: ${typeof detail.detail === "string" ? detail.detail : JSON.stringify(detail.detail)}`);
  }
  return response.status === 204 ? null : response.json();
}

async function connect() {
  state.token = $("token").value.trim();
  sessionStorage.setItem("hredm-token", state.token);
  try {
    await loadBehaviorNames();
    await loadUsers();
    await Promise.all([loadConditions(), loadStudies(), loadRobots(true)]);
    state.house = await api("GET", "/api/house");
    const png = await fetch("/api/house.png", { headers: { "Authorization": `Bearer ${state.token}` } });
    state.houseImage = await createImageBitmap(await png.blob());
    drawHouse();
    setStatus("connected");
    await rejoin();
  } catch (error) { setStatus(`cannot connect: ${error.message}`); }
}

async function loadBehaviorNames() {
  for (const name of await api("GET", "/api/catalogs")) {
    for (const b of (await api("GET", `/api/catalogs/${name}`)).behaviors) state.behaviorNames[b.id] = b.name;
  }
}

/** After a reload (or from a second console): follow the session this service runs for the chosen user, or any
 * it runs, as it stands (its controls, its open proposal with the time it has left, paused or not). */
async function rejoin() {
  const live = await api("GET", "/api/sessions");
  const session = live.find((s) => s.user_id === state.user) ?? live[0];
  if (!session) return;
  if (session.user_id !== state.user) { $("user-select").value = session.user_id; await selectUser(session.user_id); }
  if (session.study) state.studyRun = { ...session.study, userId: session.user_id, studyId: session.study.id };
  await driveSession(session, session.mode);
  setStatus(`session ${session.id} (${session.mode}) ${session.state}`);
}
async function loadUsers(selectId) {
  const users = await api("GET", "/api/users");
  const select = $("user-select");
  select.innerHTML = "";
  for (const user of users) {
    const option = document.createElement("option");
    option.value = user.id;
    option.textContent = `${user.display_name} (${LEARNERS[user.learner] ?? user.learner})`;
    option.title = `${user.id}, learner ${user.learner}`;
    select.appendChild(option);
  }
  if (selectId) select.value = selectId;
  if (select.value) await selectUser(select.value);
}

async function selectUser(userId) {
  if (voice.userId !== null && voice.userId !== userId) {
    closeVoiceCheck("Another user was chosen: the voice check was canceled, nothing was kept.");
  }
  state.user = userId;
  Answering.setOff($("voice-check"), voice.userId !== null);
  const [user, model, log] = await Promise.all([api("GET", `/api/users/${userId}`),
                                                api("GET", `/api/users/${userId}/model`),
                                                api("GET", `/api/interactions?user_id=${userId}`)]);
  drawUserChannels(user);
  drawModel(model);
  $("log").querySelector("tbody").innerHTML = "";
  state.rewards = [];
  for (const row of log) addLogRow(row);
  drawRewards();
}

const CHANNEL_NAMES = { nod: "a nod", voice: "their voice", switch: "a switch", buttons: "the Yes and No buttons" };

/** The user's channels, and beside them how their last nod check read them and their last voice check heard them. */
function drawUserChannels(user) {
  const ways = user.answering.channels.map((c) => CHANNEL_NAMES[c] ?? c).join(", ");
  $("user-channels").textContent = `${user.display_name} answers by ${ways}. ${nodCheckText(user.gesture_check)} `
    + voiceCheckText(user.voice_check);
}

function nodCheckText(check) {
  if (!check) return "Nod check: not done yet.";
  const read = `${check.nods} of ${check.asked} nods and ${check.shakes} of ${check.asked} shakes read, `
    + `${check.false_nods} false nod(s)`;
  const when = check.checked.slice(0, 10);
  return check.reliable ? `Nod check (${when}): reliable (${read}).`
    : `Nod check (${when}): not reliable: ${check.reasons.join("; ")} (${read}).`;
}

async function startNodCheck() {
  if (!state.session) return;
  const seconds = JSON.parse($("nod-check").dataset.seconds ?? "{}");  // the phases' lengths (tests shorten them)
  try {
    await api("POST", `/api/sessions/${state.session.id}/gesture-check`, seconds);
    $("nod-check").disabled = true;
    $("nod-check-result").textContent = "";
  } catch (error) { $("nod-check-say").textContent = error.message; }
}

function followNodCheck(event) {
  const say = $("nod-check-say");
  if (event.phase === "done") {
    say.textContent = "The nod check has ended. Resume the session when ready.";
    $("nod-check-result").textContent = nodCheckText(event.result);
    Answering.announceStatus(`Nod check: ${event.result.reliable ? "reliable" : "not reliable"}.`);
    $("nod-check").disabled = !state.session || state.session.mode !== "camera";
    if (state.user) api("GET", `/api/users/${state.user}`).then(drawUserChannels).catch(() => {});
  } else if (event.phase === "canceled") {
    say.textContent = "The nod check was stopped: nothing was kept.";
  } else {
    say.textContent = `Tell the user: "${event.instruction}" (${event.seconds} s)`;
    Answering.announceStatus(`Tell the user: ${event.instruction}`);
  }
}

// -- the voice check: yes 5 times, no 5 times, another word 3 times, 2 s each from the microphone; each take goes
// to the service as a WAV file as soon as it is recorded, and waits there (in its memory only) for the check.

const VOICE_PLAN = [...Array(5).fill("yes"), ...Array(5).fill("no"), ...Array(3).fill("other")];
const VOICE_SAY = { yes: "Say “yes”", no: "Say “no”", other: "Say another word (not yes or no)" };
const TAKE_SECONDS = 2.0;
// round: which opening of the recorder a take belongs to (a take still under way when it closes is dropped)
const voice = { userId: null, takes: [], stream: null, context: null, node: null, recording: null, busy: false,
                round: 0, synced: true };

/** Counts of one check's verdict: at the user's adapted threshold (leave-one-out) where there is one. */
function voiceCounts(check) {
  const at = check.adapted ?? check.heard;
  return `yes heard ${at.yes.yes} of ${check.takes.yes}, no heard ${at.no.no} of ${check.takes.no}, `
    + `${at.no.yes + at.other.yes} false yes`;
}

function voiceCheckText(check) {
  if (!check) return "Voice check: not done yet.";
  const when = check.checked.slice(0, 10);
  const threshold = check.yes_threshold == null ? "usual yes threshold"
    : `yes threshold adapted to ${check.yes_threshold.toFixed(2)}`;
  return check.only_channel
    ? `Voice check (${when}): voice can be this user's only channel (${voiceCounts(check)}; ${threshold}).`
    : `Voice check (${when}): voice should not be this user's only channel: ${check.reasons.join("; ")} `
      + `(${voiceCounts(check)}; ${threshold}).`;
}

/** The verdict in plain words, for the recorder's result. */
function voiceCheckDetail(check) {
  const usual = `At the usual setting: ${voiceCounts({ ...check, adapted: null })}.`;
  const adapted = check.yes_threshold == null
    ? "No adaptation was needed: the usual yes threshold hears this user."
    : `Adapted to this user: yes threshold ${check.yes_threshold.toFixed(2)}; with each take judged by a `
      + `threshold fitted without it: ${voiceCounts(check)}. Sessions started from now on use it.`;
  const verdict = check.only_channel
    ? "Voice can be this user's only channel: every yes was heard and no false yes came."
    : `Voice should not be this user's only channel: ${check.reasons.join("; ")}. Keep another channel beside it.`;
  const kept = check.kept_recordings ? "The recordings were kept with the user." : "The recordings were not kept.";
  return [verdict, usual, adapted, kept].join("\n");  // one line each (white-space: pre-line)
}

function voiceSay(text, announce = true) {
  $("voice-check-say").textContent = text;
  if (announce) Answering.announceStatus(text);
}

/** The recorder's controls and progress as the takes stand. */
function drawRecorder() {
  const n = voice.takes.length, total = VOICE_PLAN.length, done = n >= total;
  $("voice-check-progress").max = total;
  $("voice-check-progress").value = n;
  $("voice-check-count").textContent = `${n} of ${total}`;
  const record = $("voice-record");
  record.textContent = done ? "Record" : `Record take ${n + 1} of ${total}: ${VOICE_SAY[VOICE_PLAN[n]]}`;
  Answering.setOff(record, voice.busy || done);
  Answering.setOff($("voice-redo"), voice.busy || n === 0);
  Answering.setOff($("voice-run"), voice.busy || !done);
  Answering.setOff($("voice-cancel"), false);
}

async function openVoiceCheck() {
  const button = $("voice-check");
  if (Answering.isOff(button) || !state.user || voice.userId !== null) return;
  voice.userId = state.user;
  voice.takes = [];
  voice.round += 1;
  voice.synced = true;
  Answering.setOff(button, true);
  try {
    await api("DELETE", `/api/users/${voice.userId}/voice-check/takes`);  // a fresh start
    await startVoiceMic();
  } catch (error) {
    closeVoiceCheck(`Voice check not started: ${error.message}`);
    return;
  }
  $("voice-recorder").hidden = false;
  button.setAttribute("aria-expanded", "true");
  $("voice-check-result").textContent = "";
  drawRecorder();
  voiceSay(`Voice check: ${VOICE_PLAN.length} takes of 2 s. Press Record, then ask the user: `
           + `${VOICE_SAY[VOICE_PLAN[0]]}.`);
  $("voice-record").focus();
}

async function startVoiceMic() {
  voice.stream = await navigator.mediaDevices.getUserMedia({
    audio: { channelCount: 1, echoCancellation: true, noiseSuppression: true } });  // as the voice channel hears
  const context = new AudioContext({ sampleRate: 16000 });
  const source = context.createMediaStreamSource(voice.stream);
  const node = context.createScriptProcessor(2048, 1, 1);
  node.onaudioprocess = (e) => {
    const take = voice.recording;
    if (!take) return;
    const input = e.inputBuffer.getChannelData(0);
    const n = Math.min(input.length, take.samples.length - take.filled);
    take.samples.set(input.subarray(0, n), take.filled);
    take.filled += n;
    if (take.filled >= take.samples.length) { voice.recording = null; take.done(); }
  };
  source.connect(node); node.connect(context.destination);
  voice.context = context; voice.node = node;
}

function stopVoiceMic() {
  if (voice.recording) voice.recording.fail(new Error("the recorder was closed"));
  if (voice.node) voice.node.disconnect();
  if (voice.context) voice.context.close();
  if (voice.stream) for (const track of voice.stream.getTracks()) track.stop();
  voice.stream = voice.context = voice.node = voice.recording = null;
}

/** ``seconds`` of the microphone (16 kHz), as float samples. */
function recordSamples(seconds) {
  return new Promise((resolve, reject) => {
    const take = { samples: new Float32Array(Math.round(seconds * 16000)), filled: 0 };
    const timer = setTimeout(() => { voice.recording = null; reject(new Error("the microphone sent no audio")); },
                             seconds * 1000 + 3000);
    take.done = () => { clearTimeout(timer); resolve(take.samples); };
    take.fail = (error) => { clearTimeout(timer); reject(error); };
    voice.recording = take;
  });
}

/** A WAV file (16 kHz mono 16-bit PCM) of float samples. */
function wavOf(samples, rate = 16000) {
  const view = new DataView(new ArrayBuffer(44 + 2 * samples.length));
  const text = (at, word) => [...word].forEach((c, i) => view.setUint8(at + i, c.charCodeAt(0)));
  text(0, "RIFF"); view.setUint32(4, 36 + 2 * samples.length, true); text(8, "WAVE");
  text(12, "fmt "); view.setUint32(16, 16, true); view.setUint16(20, 1, true); view.setUint16(22, 1, true);
  view.setUint32(24, rate, true); view.setUint32(28, 2 * rate, true); view.setUint16(32, 2, true);
  view.setUint16(34, 16, true); text(36, "data"); view.setUint32(40, 2 * samples.length, true);
  for (let i = 0; i < samples.length; i++) {
    view.setInt16(44 + 2 * i, Math.max(-32768, Math.min(32767, Math.round(samples[i] * 32767))), true);
  }
  return new Blob([view.buffer], { type: "audio/wav" });
}

/** One take (a WAV file) to the service, for the user's check; the takes it holds now, per label. */
async function uploadTake(userId, label, wav) {
  return api("POST", `/api/users/${userId}/voice-check/takes?label=${label}`, wav, 30000, "audio/wav");
}

/** The service holds exactly the takes recorded here (after a redo, or when it discarded them after 30 minutes). */
async function syncTakes() {
  voice.synced = false;
  await api("DELETE", `/api/users/${voice.userId}/voice-check/takes`);
  for (const take of voice.takes) await uploadTake(voice.userId, take.label, take.wav);
  voice.synced = true;
}

async function recordTake() {
  const n = voice.takes.length;
  if (Answering.isOff($("voice-record")) || voice.busy || n >= VOICE_PLAN.length) return;
  const label = VOICE_PLAN[n], round = voice.round;
  voice.busy = true;
  drawRecorder();
  voiceSay(`Recording take ${n + 1}: ${VOICE_SAY[label]} now.`);
  try {
    const wav = wavOf(await recordSamples(TAKE_SECONDS));
    await uploadTake(voice.userId, label, wav);
    if (round !== voice.round) return;  // canceled meanwhile: closing the recorder discards the service's takes
    voice.takes.push({ label, wav });
    const next = voice.takes.length;
    voiceSay(next < VOICE_PLAN.length
      ? `Take ${next} of ${VOICE_PLAN.length} recorded. Next: ${VOICE_SAY[VOICE_PLAN[next]]}.`
      : "All takes recorded. Run the check, or redo the last take.");
  } catch (error) {
    if (round === voice.round) voiceSay(`Take ${n + 1} not recorded (${error.message}): record it again.`);
  } finally {
    if (round === voice.round) { voice.busy = false; drawRecorder(); }
  }
}

async function redoTake() {
  if (Answering.isOff($("voice-redo")) || voice.busy || !voice.takes.length) return;
  voice.busy = true;
  const last = voice.takes.pop(), round = voice.round;
  drawRecorder();
  try {
    await syncTakes();
    if (round !== voice.round) return;
    voiceSay(`The last take is discarded: record it again (${VOICE_SAY[last.label]}).`);
  } catch (error) {
    if (round !== voice.round) return;
    voice.takes.push(last);
    voiceSay(`The last take could not be discarded (${error.message}): try again.`);
  } finally {
    if (round === voice.round) { voice.busy = false; drawRecorder(); }
  }
}

async function runVoiceCheck() {
  if (Answering.isOff($("voice-run")) || voice.busy) return;
  voice.busy = true;
  const round = voice.round;
  drawRecorder();
  voiceSay("Checking how the robot hears these takes (a few seconds)…");
  const path = `/api/users/${voice.userId}/voice-check`, body = { keep_recordings: $("voice-keep").checked };
  try {
    let check;
    if (!voice.synced) await syncTakes();  // a redo that failed half-way: the service holds other takes
    try {
      check = await api("POST", path, body, 120000);
    } catch (error) {
      if (!error.message.startsWith("409")) throw error;
      await syncTakes();  // the service no longer holds them all (discarded after 30 minutes): send them again
      check = await api("POST", path, body, 120000);
    }
    if (round !== voice.round) return;  // canceled meanwhile (what the service kept stays: the user's page says it)
    const userId = voice.userId;
    closeVoiceCheck(check.only_channel ? "Voice check done: voice can be this user's only channel."
                                       : "Voice check done: voice should not be this user's only channel.");
    $("voice-check-result").textContent = voiceCheckDetail(check);
    if (state.user === userId) api("GET", `/api/users/${userId}`).then(drawUserChannels).catch(() => {});
  } catch (error) {
    if (round !== voice.round) return;
    voiceSay(`The check did not run (${error.message}).`);
    voice.busy = false;
    drawRecorder();
  }
}

/** Close the recorder (the microphone off), saying ``why``; the service's pending takes are discarded. */
function closeVoiceCheck(why) {
  const userId = voice.userId;
  stopVoiceMic();
  voice.userId = null;
  voice.takes = [];
  voice.busy = false;
  voice.round += 1;
  const button = $("voice-check"), recorder = $("voice-recorder");
  button.setAttribute("aria-expanded", "false");
  Answering.setOff(button, !state.user);
  if (recorder.contains(document.activeElement)) button.focus();  // the focus never falls to the page
  recorder.hidden = true;
  $("voice-check-say").textContent = "";
  $("voice-check-result").textContent = why;
  Answering.announceStatus(why);
  if (userId) api("DELETE", `/api/users/${userId}/voice-check/takes`).catch(() => {});
}

function cancelVoiceCheck() {
  if (Answering.isOff($("voice-cancel")) || voice.userId === null) return;
  closeVoiceCheck("Voice check canceled: nothing was kept.");
}

async function createUser() {
  const name = $("new-user-name").value.trim();
  if (!name) { setStatus("give the new user a display name"); return; }
  try {
    const user = await api("POST", "/api/users", { display_name: name, learner: $("new-user-learner").value });
    $("new-user-name").value = "";
    await loadUsers(user.id);
    setStatus(`created ${user.display_name}`);
  } catch (error) { setStatus(error.message); }
}

async function startSession() {
  if (!state.user) { setStatus("choose or create a user first"); return; }
  if (state.studyRun) { setStatus("a study condition is running: stop it first"); return; }
  try {
    const body = sessionBody($("mode").value);
    const session = await api("POST", "/api/sessions", { user_id: state.user, ...body });
    state.studyRun = null;
    await driveSession(session, session.mode);
    setStatus(`session ${session.id} (${session.mode}) running`);
  } catch (error) { setStatus(error.message); }
}

/** A mode menu's choice as a session's fields: "camera on the robot" is a camera session taking the robot's own
 * camera (on the topic typed, or the service's default for that robot). */
function sessionBody(choice) {
  if (choice !== "robot-camera") return { mode: choice };
  const topic = $("camera-topic").value.trim();
  return { mode: "camera", camera: "robot", ...(topic ? { camera_topic: topic } : {}) };
}

/** The session view follows a started session: its socket, the controls, the camera's frames (the browser's,
 * unless the session takes the robot's). */
async function driveSession(session, mode) {
  state.session = session;
  await openSocket(session.id);
  // The user view opens on another screen with the session and the token in its fragment (never sent to a server).
  $("user-view").href = `/static/user.html#session=${session.id}&token=${encodeURIComponent(state.token)}`;
  sessionControls(session.state === "paused" ? "paused" : "running");
  $("camera").hidden = mode !== "camera";
  $("nod-check").disabled = mode !== "camera";
  showCamera(session.camera);
  if (mode === "camera" && session.camera?.source !== "robot") await startCamera();
}

/** How the robot's camera is doing (a session's ``camera``, or a ``camera`` event): silent, bad frames, live. */
function showCamera(camera) {
  const line = $("camera-state");
  if (!camera || camera.source !== "robot") { line.textContent = ""; return; }
  const bad = Object.entries(camera.bad ?? {}).map(([why, n]) => `${n} ${why.replaceAll("_", " ")}`).join(", ");
  const says = {
    waiting: "waiting for its first frame",
    live: "live",
    silent: `silent: nothing for ${Math.round(camera.silent_seconds ?? 0)} s (is the robot's camera running?)`,
    bad: `sending frames that cannot be used${camera.last_bad ? ` (${camera.last_bad})` : ""}`,
    stopped: "stopped",
  }[camera.state] ?? camera.state;
  line.textContent = `robot camera ${camera.topic}: ${says}${bad ? `; dropped as bad: ${bad}` : ""}`;
  line.className = camera.state === "silent" || camera.state === "bad" ? "error" : "";
}

/** Pause while running, Resume while paused, Stop while either (off, not disabled: the focus stays on them). */
function sessionControls(now) {
  Answering.setOff($("pause"), now !== "running");
  Answering.setOff($("resume"), now !== "paused");
  Answering.setOff($("stop"), now !== "running" && now !== "paused" && now !== "stopping");
}

function endControls() {
  sessionControls("ended");
  Answering.setPaused(false);
  $("nod-check").disabled = true;
  stopCamera();
  $("camera").hidden = true;
}

async function openSocket(sessionId) {
  if (state.socket) state.socket.close();
  // nothing of another session's (or of this one's before a break) proposal stays on screen: the socket's first
  // message says what is open now (found by the second review: a yes answered another user's proposal)
  Answering.reset();
  // A single-use ticket opens the socket: the API token itself never goes into a URL.
  const { ticket } = await api("POST", `/api/sessions/${sessionId}/ticket`);
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const socket = new WebSocket(`${scheme}://${location.host}/api/sessions/${sessionId}/ws?ticket=${encodeURIComponent(ticket)}`);
  socket.onmessage = (message) => handle(JSON.parse(message.data));
  socket.onclose = () => {
    if (state.socket !== socket) return;  // replaced by a newer one
    setStatus("session socket closed");
    setTimeout(() => reconnect(sessionId), 2000);
  };
  state.socket = socket;
}

/** The socket closed (a network break, the service restarting): while the session lives, open a new one, whose
 * first message rebuilds the view; once it has ended, say so. */
async function reconnect(sessionId, tries = 5) {
  if (!state.session || state.session.id !== sessionId) return;
  try {
    const session = await api("GET", `/api/sessions/${sessionId}`);
    if (session.state === "running" || session.state === "paused") { await openSocket(sessionId); return; }
    sessionState(session);
  } catch (error) {
    if (error.message.startsWith("404")) { sessionState({ state: "ended" }); return; }
    if (tries > 1) setTimeout(() => reconnect(sessionId, tries - 1), 2000);
  }
}

function handle(event) {
  switch (event.type) {
    case "hello": rebuild(event); break;
    case "proposal": showProposal(event); break;
    case "consent": hideProposal(consentText(event)); break;
    case "answer_time": Answering.timeLeft(event); break;
    case "ask_again": setStatus("not understood: please say yes or no"); Answering.announce("Please say yes or no."); break;
    case "heard": if (event.kind !== "ignored") setStatus(`heard: ${event.answer ?? event.reason}`); break;
    case "after": askFeelingNow(); break;
    case "robot": state.robot = event; drawHouse(); break;
    case "robot_stop":  // the robot's answer to a cancel, or (once) that it has not answered yet: still cancelling
      setStatus(event.acknowledged ? `the robot confirmed it stopped (${event.what})`
        : `stopping: the robot has not confirmed it stopped (${event.what}); still cancelling`);
      break;
    case "outcome": {
      const said = `${behaviorName(event.behavior)}: ${event.result}${event.place ? ` at ${event.place.replaceAll("_", " ")}` : ""}`;
      $("robot-pos").textContent = said;
      Answering.announceStatus(`The robot: ${said}`);
      break;
    }
    case "gesture_check": followNodCheck(event); break;
    case "dropped": setStatus(`paused: a ${event.via} answer was heard and not taken`); break;
    case "interaction": addLogRow(event); drawRewards(); break;
    case "model": refreshModel(); break;
    case "faces": drawFaces(event); break;
    case "camera": showCamera(event); break;
    case "observation": if (event.emotion) drawBars(event); break;
    case "waiting": setStatus(`waiting: ${event.reason}`); break;
    case "goal": if (Answering.proposal === null) setStatus("the user is happy: nothing to propose"); break;
    case "state": sessionState(event); break;
    case "error": setStatus(`error: ${event.detail}`); break;
  }
  if (state.studyRun) followStudy(event);
}

/** What the socket's first message says: the session as it stands, the open proposal and its time included. */
function rebuild(event) {
  if (event.robot) { state.robot = event.robot; drawHouse(); }
  showCamera(event.camera);
  Answering.setSettings(event.answering ?? null);
  sessionState(event);
  if (event.checking) {  // a nod check runs (started before a reload, or from another console)
    $("nod-check").disabled = true;
    $("nod-check-say").textContent = "A nod check is running: the session resumes when it has ended.";
  }
  if (event.asking && event.proposal != null) {
    if (Answering.proposal !== event.proposal) {
      Answering.show({ id: event.proposal, text: event.proposal_text ?? behaviorName(event.asking),
                       answer_seconds: event.answering?.answer_seconds ?? event.seconds_left,
                       seconds_left: event.seconds_left }, true);
    }
  } else if (Answering.proposal !== null) {
    Answering.hide("nothing proposed");
  }
}

function sessionState(event) {
  const now = event.state;
  if (now === "paused" || now === "running") {
    sessionControls(now);
    Answering.setPaused(now === "paused");
  } else if (["stopped", "ended", "failed", "stopping"].includes(now)) {
    endControls();
    Answering.setPaused(false);
    if (Answering.proposal !== null) Answering.hide("the session ended: nothing is asked");
  }
  // stopping: the session has ended, the robot has yet to confirm the cancel (retried until it does)
  if (now === "stopping") setStatus("stopping: the robot has not confirmed it stopped; still cancelling");
  else setStatus(`session ${now}${event.note ? ` (${event.note})` : ""}`);
}

function consentText(event) {
  if (event.via === "stopped") return "stopped: no answer, and nothing learned";
  if (event.via === "unclear") return "not understood: no answer, and nothing learned";
  if (event.via === "timeout") return "no answer in time: no";
  return `answer: ${event.consent === "accepted" ? "yes" : "no"} (${event.via})`;
}

function showProposal(event) {
  state.proposal = event.id;  // an answer names the proposal it answers
  $("emotion-prompt").textContent = "";
  Answering.show(event);
}

function hideProposal(text) { Answering.hide(text); }

/** Simulation mode: the reward waits on the emotion after the behavior; ask for it (the loop is not hung). */
function askFeelingNow() {
  if (!state.session || state.session.mode !== "simulation") return;
  // announced, and the focus left where the caregiver has it
  $("emotion-prompt").textContent = "How does the user feel now? Choose their emotion.";
  Answering.announceStatus("How does the user feel now? Choose their emotion.");
}

function send(command) {
  if (state.socket && state.socket.readyState === WebSocket.OPEN) state.socket.send(JSON.stringify(command));
}

/** Pause, resume or stop, over REST: the service's answer confirms it (a socket can die silently, found by the
 * second review). Stop goes first, before anything else: at once the console takes no answer, the command goes on
 * the socket too (in order with any answer sent before it) and the button stays "stopping" until the service
 * confirms. The focus stays on the pressed control (off now): a second press must not start or resume anything
 * (found by the third review). */
async function control(action) {
  const button = $(action);
  if (!state.session || Answering.isOff(button)) return;
  const session = state.session;
  if (action === "stop") {
    Answering.reset();
    sessionControls("stopping");
    setStatus("stopping the robot…");
    send({ type: "control", action });
  }
  try {
    const now = await api("POST", `/api/sessions/${session.id}/control`, { action }, 5000);
    if (action === "stop") {  // answered at once: a robot that has not confirmed yet is still being cancelled
      endControls();
      setStatus(now.state === "stopping" ? "stopping: the robot has not confirmed it stopped; still cancelling"
        : "stopped: the session has ended");
      return;
    }
    sessionState(now);
  } catch (error) {
    if (action === "stop" && error.message.startsWith("404")) { endControls(); return; }
    setStatus(action === "stop" ? `not stopped (${error.message}): press Stop again` : error.message);
    if (action === "stop") Answering.setOff($("stop"), false);
  }
}

async function toggleMic() {
  const button = $("mic");
  if (Answering.micOn) {
    Answering.stopMic();
  } else {
    try {
      await Answering.startMic((buffer) => {
        if (state.socket?.readyState !== WebSocket.OPEN) return false;
        state.socket.send(buffer);
        return true;
      });
    } catch (error) { setStatus(`no microphone: ${error.message}`); }
  }
  button.setAttribute("aria-pressed", String(Answering.micOn));
  button.textContent = Answering.micOn ? "Microphone on" : "Microphone off";
}

function enterEmotion(emotion) {
  if (!state.socket) { setStatus("start a session first"); return; }
  $("emotion-prompt").textContent = "";
  state.socket.send(JSON.stringify({ type: "emotion", emotion }));
}

// -- camera ------------------------------------------------------------------------------------------------

async function startCamera() {
  state.camera = await navigator.mediaDevices.getUserMedia({ video: { width: 640, height: 480 }, audio: false });
  $("video").srcObject = state.camera;
  const canvas = document.createElement("canvas");
  canvas.width = 640; canvas.height = 480;
  // 15 frames a second at most (one in flight): head pose needs it to see a nod (at 6.7 frames a second it never
  // did, found by the third review)
  state.cameraTimer = setInterval(() => {
    if (state.sending || !state.socket || state.socket.readyState !== WebSocket.OPEN) return;
    canvas.getContext("2d").drawImage($("video"), 0, 0, canvas.width, canvas.height);
    state.sending = true;
    canvas.toBlob(async (blob) => {
      state.socket.send(await blob.arrayBuffer());
      state.sending = false;
    }, "image/jpeg", 0.8);
  }, 66);
}

function stopCamera() {
  clearInterval(state.cameraTimer);
  if (state.camera) for (const track of state.camera.getTracks()) track.stop();
  state.camera = null;
}

function drawFaces(event) {
  const overlay = $("overlay"), ctx = overlay.getContext("2d");
  ctx.clearRect(0, 0, overlay.width, overlay.height);
  const sx = overlay.width / event.width, sy = overlay.height / event.height;
  ctx.strokeStyle = "#0f0"; ctx.lineWidth = 2; ctx.fillStyle = "#0f0"; ctx.font = "12px sans-serif";
  for (const face of event.faces) {
    if (!face.box) continue;
    const [x, y, w, h] = face.box;
    ctx.strokeRect(x * sx, y * sy, w * sx, h * sy);
    ctx.fillText(`#${face.track_id} ${face.emotion ?? "uncertain"}`, x * sx, y * sy - 3);
  }
  $("faces").textContent = event.faces.length ? `${event.faces.length} face(s); target: ${event.target.emotion ?? event.target.reason}` : "no face";
  if (event.target && event.target.probabilities) drawBars(event.target);
}

function drawBars(observation) {
  const bars = $("emotion-bars");
  bars.innerHTML = "";
  const probabilities = observation.probabilities ?? Object.fromEntries(EMOTIONS.map((e) => [e, e === observation.emotion ? 1 : 0]));
  for (const emotion of EMOTIONS) {
    const p = probabilities[emotion] ?? 0;
    const row = document.createElement("div");
    row.className = "bar";
    row.innerHTML = `<span>${emotion}</span><div style="width:${Math.round(p * 150)}px"></div><span>${p.toFixed(2)}</span>`;
    bars.appendChild(row);
  }
}

// -- house -------------------------------------------------------------------------------------------------

function drawHouse() {
  const canvas = $("house"), ctx = canvas.getContext("2d");
  if (!state.house || !state.houseImage) return;
  const { width, height } = state.house;
  const scale = Math.min(canvas.width / width, canvas.height / height);
  const px = (x, y) => [x * scale, canvas.height - y * scale];
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  ctx.drawImage(state.houseImage, 0, canvas.height - height * scale, width * scale, height * scale);
  ctx.fillStyle = "#26c"; ctx.font = "10px sans-serif";
  for (const [name, pose] of Object.entries(state.house.places)) {
    const [x, y] = px(pose.x, pose.y);
    ctx.beginPath(); ctx.arc(x, y, 3, 0, 2 * Math.PI); ctx.fill();
    ctx.fillText(name.replaceAll("_", " "), x + 4, y - 4);
  }
  const robot = state.robot;
  if (!robot) return;
  if (robot.plan && robot.plan.length) {
    ctx.strokeStyle = "#e80"; ctx.setLineDash([5, 4]); ctx.beginPath();
    robot.plan.forEach(([x, y], i) => { const [u, v] = px(x, y); i ? ctx.lineTo(u, v) : ctx.moveTo(u, v); });
    ctx.stroke(); ctx.setLineDash([]);
  }
  const [x, y] = px(robot.x, robot.y);
  ctx.fillStyle = "#d22"; ctx.beginPath(); ctx.arc(x, y, 0.22 * scale, 0, 2 * Math.PI); ctx.fill();
  ctx.strokeStyle = "#000"; ctx.beginPath(); ctx.moveTo(x, y);
  ctx.lineTo(x + 0.35 * scale * Math.cos(robot.yaw), y - 0.35 * scale * Math.sin(robot.yaw)); ctx.stroke();
  // A robot on the bus reports the distance and time it has left (Nav2's feedback).
  const left = robot.distance_remaining != null
    ? `, ${robot.distance_remaining.toFixed(1)} m${robot.time_remaining != null ? `, about ${Math.round(robot.time_remaining)} s` : ""} to go`
    : "";
  $("robot-pos").textContent = `robot at (${robot.x.toFixed(2)}, ${robot.y.toFixed(2)})${robot.behavior ? ` for ${robot.behavior}` : ""}${left}`;
  canvas.setAttribute("aria-label", `map of the house: ${$("robot-pos").textContent}`);
}

// -- model, rewards, log -----------------------------------------------------------------------------------

async function refreshModel() { if (state.user) drawModel(await api("GET", `/api/users/${state.user}/model`)); }

/** A cell's colour for a value (red above zero, blue below), and the text colour that reads on it (AA). */
function cellColors(v, scale) {
  const base = v >= 0 ? [200, 60, 40] : [40, 90, 200];
  const a = Math.min(1, Math.abs(v) / scale);
  const rgb = base.map((c) => Math.round(255 + (c - 255) * a));  // the colour over the white page
  const lum = (c) => { c /= 255; return c <= 0.03928 ? c / 12.92 : ((c + 0.055) / 1.055) ** 2.4; };
  const l = 0.2126 * lum(rgb[0]) + 0.7152 * lum(rgb[1]) + 0.0722 * lum(rgb[2]);
  const text = (l + 0.05) / 0.05 >= 1.05 / (l + 0.05) ? "#000" : "#fff";
  return { background: `rgb(${rgb.join(",")})`, color: text };
}

function formatValue(v) { return (Math.abs(v) < 0.0005 ? 0 : v).toFixed(3); }  // never "-0.000"

function drawModel(model) {
  // one scale for the whole table (at least 0.1, so that a fresh table's tiny values stay pale)
  const scale = Math.max(0.1, ...model.values.flat().map(Math.abs));
  const table = $("qtable");
  const head = el("tr", {}, el("th", { scope: "col" }, "emotion"),
                  ...model.behaviors.map((b) => el("th", { scope: "col", title: b }, behaviorName(b))));
  const rows = model.emotions.map((emotion, s) => el("tr", {}, el("th", { scope: "row" }, emotion),
    ...model.values[s].map((v) => { const td = el("td", {}, formatValue(v)); Object.assign(td.style, cellColors(v, scale)); return td; })));
  table.replaceChildren(el("caption", { className: "visually-hidden" }, "Expected value of each behavior in each emotion"), head, ...rows);
  table.dataset.version = model.version;
}

function addLogRow(row) {
  const tr = document.createElement("tr");
  const unanswered = ["stopped", "unclear", "paused"].includes(row.consent_via);
  const answer = unanswered ? `no answer (${row.consent_via})` : `${row.accepted ? "yes" : "no"} (${row.consent_via})`;
  for (const cell of [row.time.slice(11, 19), row.emotion_before, behaviorName(row.behavior), answer, row.outcome,
                      row.emotion_after ?? "-",
                      row.reward === null ? "-" : row.reward.toFixed(2)]) {
    const td = document.createElement("td"); td.textContent = cell; tr.appendChild(td);
  }
  $("log").querySelector("tbody").prepend(tr);
  if (row.reward !== null) state.rewards.push(row.reward);
}

function drawRewards() {
  const canvas = $("rewards"), ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const y = (r) => canvas.height / 2 - r * (canvas.height / 2 - 8);
  ctx.strokeStyle = "#aaa"; ctx.beginPath(); ctx.moveTo(0, y(0)); ctx.lineTo(canvas.width, y(0)); ctx.stroke();
  const rewards = state.rewards.slice(-120), step = canvas.width / Math.max(rewards.length, 1);
  ctx.fillStyle = "#48c";
  rewards.forEach((r, i) => ctx.fillRect(i * step, Math.min(y(r), y(0)), Math.max(step - 1, 1), Math.abs(y(r) - y(0))));
  const mean = rewards.length ? rewards.reduce((a, b) => a + b, 0) / rewards.length : 0;
  canvas.setAttribute("aria-label", rewards.length
    ? `rewards of the last ${rewards.length} interactions: mean ${mean.toFixed(2)}, last ${rewards[rewards.length - 1].toFixed(2)}`
    : "no rewards yet");
}

// -- wiring ------------------------------------------------------------------------------------------------

window.addEventListener("DOMContentLoaded", () => {
  const fromHash = new URLSearchParams(location.hash.slice(1)).get("token");
  $("token").value = fromHash ?? sessionStorage.getItem("hredm-token") ?? "";
  $("connect").onclick = connect;
  $("create-user").onclick = createUser;
  $("user-select").onchange = (e) => selectUser(e.target.value);
  $("start").onclick = startSession;
  const cameraChoice = () => {
    const robot = $("mode").value === "robot-camera" || $("study-mode").value === "robot-camera";
    document.querySelector(".robot-camera-topic").hidden = !robot;
  };
  $("mode").onchange = cameraChoice;
  $("study-mode").onchange = cameraChoice;
  Answering.attach(send);  // the console never takes the focus to a proposal: it offers the way there (F2, a link)
  $("answer-now").onclick = (event) => { event.preventDefault(); Answering.goToProposal(); };
  $("accept").onclick = () => Answering.reply(true);
  $("decline").onclick = () => Answering.reply(false);
  $("more-time").onclick = () => Answering.moreTime();
  $("mic").onclick = toggleMic;
  $("nod-check").onclick = startNodCheck;
  $("voice-check").onclick = openVoiceCheck;
  $("voice-record").onclick = recordTake;
  $("voice-redo").onclick = redoTake;
  $("voice-run").onclick = runVoiceCheck;
  $("voice-cancel").onclick = cancelVoiceCheck;
  document.addEventListener("keydown", Answering.onKey);
  $("pause").onclick = () => control("pause");
  $("resume").onclick = () => control("resume");
  $("stop").onclick = () => control("stop");
  $("robots-refresh").onclick = () => loadRobots().catch((error) => robotsMessage(error.message, true));
  $("study-create").onclick = createStudy;
  $("study-select").onchange = (e) => selectStudy(e.target.value).catch((error) => studyMessage(error.message));
  $("study-enroll").onclick = enroll;
  $("study-submit").onclick = submitAnswers;
  for (const button of document.querySelectorAll("#emotion-buttons button")) {
    button.onclick = () => enterEmotion(button.dataset.emotion);
  }
  if ($("token").value) connect();
});
