"use strict";
// The console's study panel (loaded after console.js, whose helpers and state it uses).
// -- study -------------------------------------------------------------------------------------------------
// The experimenter runs a blinded study: conditions appear by their neutral labels (A, B, …) only. The service
// never says which decision model a label stands for, and nothing here shows one (only the New study form lists
// the models, to choose from).

function studyMessage(text) { $("study-message").textContent = text; }

/** After an action that removed or disabled the control that had the focus: the focus goes to ``id`` (never
 * dropped to the page). */
function focusOn(id) { const target = typeof id === "string" ? $(id) : id; if (target) target.focus(); }

async function loadConditions() {
  const names = await api("GET", "/api/studies/conditions");
  $("study-conditions").replaceChildren(el("legend", {}, "Conditions"), ...names.map((name) =>
    el("label", {}, el("input", { type: "checkbox", value: name }), name)));
  const questionnaires = await api("GET", "/api/studies/questionnaires");
  $("study-questionnaire").replaceChildren(...questionnaires.map((name) => el("option", { value: name }, name)));
}

async function loadStudies(selectId) {
  const studies = await api("GET", "/api/studies");
  $("study-select").replaceChildren(...studies.map((s) =>
    el("option", { value: s.id, textContent: `${s.name} (${s.id}, ${s.design}: ${s.labels.join(" ")})` })));
  if (selectId) $("study-select").value = selectId;
  if ($("study-select").value) await selectStudy($("study-select").value);
  else { state.study = null; drawStudy(); }
}

async function selectStudy(studyId) {
  state.study = await api("GET", `/api/studies/${studyId}`);
  if (state.sheet && state.sheet.studyId !== studyId) hideQuestionnaire();
  drawStudy();
}

async function createStudy() {
  const name = $("study-name").value.trim();
  const boxes = [...document.querySelectorAll("#study-conditions input:checked")];
  const conditions = boxes.map((box) => box.value);
  if (!name || !conditions.length) {
    $("study-new-message").textContent = "give the study a name and its conditions";
    return;
  }
  $("study-create").disabled = true;  // before the request: a double click makes one study
  try {
    const study = await api("POST", "/api/studies", {
      name, conditions, design: $("study-design").value, questionnaire: $("study-questionnaire").value,
      episodes: Number($("study-episodes").value), max_proposals: Number($("study-max-proposals").value),
    });
    $("study-name").value = "";
    for (const box of boxes) box.checked = false;  // what was chosen is not left on screen for participants
    $("study-new-box").open = false;
    await loadStudies(study.id);
    $("study-new-message").textContent = `created ${study.name}: conditions ${study.labels.join(", ")}`;
    focusOn("study-select");  // the new study, chosen (the form it was made in is closed)
  } catch (error) { $("study-new-message").textContent = error.message; }
  finally { $("study-create").disabled = false; }
}

function drawStudy() {
  const study = state.study;
  $("study-enroll").disabled = !study;
  $("study-info").textContent = study
    ? `${study.design}-subject, conditions ${study.labels.join(", ")}; ${study.episodes} episode(s) per condition,`
      + ` at most ${study.max_proposals} proposals per episode`
    : "no study chosen";
  const rows = study ? study.participants.map(participantRow) : [];
  $("study-participants").querySelector("tbody").replaceChildren(...rows);
}

function participantRow(participant) {
  const { pseudonym, current } = participant, mark = (done) => (done ? "✓" : "–");
  const steps = participant.steps.map((s) => el("span", {
    className: "step",
    dataset: { testid: `step-${pseudonym}-${s.label}`, completed: s.completed, answered: s.answered },
  }, `${s.label}: ran ${mark(s.completed)}, answered ${mark(s.answered)}`));
  const step = participant.steps.find((s) => s.label === current);
  let next = "—";
  if (state.studyRun && state.studyRun.userId === participant.user_id) next = `condition ${current} running`;
  else if (participant.running_session !== null && participant.running_session !== undefined) {
    // Left running by another tab or a reload: this console can stop it, and then run the condition again.
    const id = participant.running_session;
    next = el("button", { textContent: `Stop session ${id}`, dataset: { testid: `stop-${pseudonym}` },
                          onclick: () => stopOrphan(id) });
  } else if (step && !step.completed) {
    next = el("button", { textContent: `Run condition ${current}`, dataset: { testid: `run-${pseudonym}` },
                          disabled: Boolean(state.studyRun), onclick: () => runCondition(participant) });
  } else if (step) {
    next = el("button", { textContent: `Questionnaire ${current}`, dataset: { testid: `answer-${pseudonym}` },
                          onclick: () => showQuestionnaire(participant, current) });
  }
  const remove = el("button", { className: "danger", textContent: "Delete", dataset: { testid: `delete-${pseudonym}` },
                                onclick: () => deleteParticipant(participant) });
  const cells = [pseudonym, el("span", {}, ...steps), current ?? "done", next, remove];
  return el("tr", { dataset: { testid: `participant-${pseudonym}`, current: current ?? "" } },
            ...cells.map((cell) => el("td", {}, cell)));
}

async function enroll() {
  if (!state.study) return;
  if (!$("study-consent").checked) {
    studyMessage("nobody takes part without informed consent: tick the consent box once the participant gave it");
    return;
  }
  // Before the request: one tick is one participant's consent, however often the button is clicked.
  $("study-consent").checked = false;
  $("study-enroll").disabled = true;
  try {
    const participant = await api("POST", `/api/studies/${state.study.id}/participants`, { consent: true });
    await selectStudy(state.study.id);
    studyMessage(`enrolled ${participant.pseudonym}: conditions ${participant.steps.map((s) => s.label).join(", ")}`);
    $("study-enroll").disabled = false;
    // the new participant's next step, or the message
    focusOn(document.querySelector(`[data-testid='run-${participant.pseudonym}']`) ?? $("study-message"));
  } catch (error) { studyMessage(error.message); focusOn("study-message"); }
  finally { $("study-enroll").disabled = !state.study; }
}

async function stopOrphan(sessionId) {
  try {
    await api("POST", `/api/sessions/${sessionId}/control`, { action: "stop" });
    studyMessage(`session ${sessionId} stopped: its condition can run again from its start`);
  } catch (error) { studyMessage(error.message); }
  if (state.study) await selectStudy(state.study.id).catch((error) => studyMessage(error.message));
}

async function deleteParticipant(participant) {
  if (!confirm(`Delete ${participant.pseudonym} and all their data (sessions, interactions, answers)?`)) return;
  try {
    await api("DELETE", `/api/studies/${state.study.id}/participants/${participant.user_id}`);
    if (state.sheet && state.sheet.userId === participant.user_id) hideQuestionnaire();
    if (state.studyRun && state.studyRun.userId === participant.user_id) { state.studyRun = null; endControls(); }
    await selectStudy(state.study.id);
    studyMessage(`deleted ${participant.pseudonym} and their data`);
  } catch (error) { studyMessage(error.message); }
  focusOn("study-message");  // its row is gone
}

async function runCondition(participant) {
  if (state.starting) return;  // a second click while the first start is on its way
  const body = sessionBody($("study-mode").value), studyId = state.study.id;
  state.starting = true;
  for (const button of document.querySelectorAll("[data-testid^='run-']")) button.disabled = true;
  try {
    const session = await api("POST", `/api/studies/${studyId}/participants/${participant.user_id}/session`, body);
    const mode = session.mode;
    state.studyRun = { ...session.study, userId: participant.user_id, studyId };
    hideQuestionnaire();
    // Blinded: no model is shown (its values would tell the conditions apart), and the log starts afresh.
    $("qtable").replaceChildren();
    $("log").querySelector("tbody").replaceChildren();
    state.rewards = [];
    drawRewards();
    await driveSession(session, mode);
    drawRun("enter how the participant feels (or let the camera see them)");
    drawStudy();
    setStatus(`session ${session.id} (${mode}): ${participant.pseudonym}, condition ${state.studyRun.label}`);
    focusOn("study-progress");  // the run button is disabled now
  } catch (error) {
    studyMessage(error.message);
    drawStudy();
    focusOn("study-message");
  } finally { state.starting = false; }
}

function drawRun(hint) {
  const run = state.studyRun;
  $("study-progress").textContent = `${run.participant}: Condition ${run.label} — episode`
    + ` ${Math.min(run.episodes_done + 1, run.episodes)} of ${run.episodes} (condition ${run.position} of ${run.of})`;
  $("study-hint").textContent = hint;
}

/** A study session's events, after the session view took them. */
function followStudy(event) {
  const run = state.studyRun;
  if (event.type === "proposal") drawRun("the robot proposes: the participant answers Yes or No");
  else if (event.type === "outcome") drawRun("the robot acted: enter how the participant feels now");
  else if (event.type === "episode") {
    run.episodes_done = event.done;
    drawRun(`episode ${event.done} ended${event.happy ? ": the participant is happy" : " after the most proposals"}`);
  } else if (event.type === "condition_done") conditionDone(event).catch((error) => studyMessage(error.message));
  else if (event.type === "state" && (event.state === "ended" || event.state === "failed")) {
    state.studyRun = null;  // stopped before its episodes ran: the condition runs again from its start
    endControls();
    $("study-hint").textContent = `condition ${run.label} ended before its episodes ran: run it again`;
    selectStudy(run.studyId).catch((error) => studyMessage(error.message));
  }
}

async function conditionDone(event) {
  const run = state.studyRun;
  state.studyRun = null;
  endControls();
  $("study-progress").textContent = `${run.participant}: Condition ${event.label} — done`
    + ` (condition ${event.position} of ${event.of})`;
  $("study-hint").textContent = "the participant answers the questionnaire now";
  $("study-select").value = run.studyId;
  await selectStudy(run.studyId);
  const participant = state.study.participants.find((p) => p.user_id === run.userId);
  if (participant) showQuestionnaire(participant, event.label);
}

function showQuestionnaire(participant, label) {
  const { items } = state.study.questionnaire;
  state.sheet = { studyId: state.study.id, userId: participant.user_id, label, items };
  $("study-sheet-title").textContent = `${participant.pseudonym}: questionnaire after condition ${label}`;
  $("study-sheet-items").replaceChildren(...items.map(questionItem));
  $("study-sheet-error").textContent = "";
  $("study-sheet").hidden = false;
  $("study-sheet-title").scrollIntoView({ block: "start" });
  focusOn("study-sheet-title");  // the questionnaire, where it appears (not 24 Tab stops away)
}

function hideQuestionnaire() {
  state.sheet = null;
  $("study-sheet").hidden = true;
  $("study-sheet-items").replaceChildren();
}

/** One item: a point scale as radio buttons from lowest to highest between its anchors, or a text box. */
function questionItem(item) {
  const legend = el("legend", {}, item.text, item.required === false ? " (optional)" : "");
  if (item.free_text) {
    const box = el("textarea", { id: `item-${item.id}`, maxLength: item.free_text, rows: 3 });
    box.setAttribute("aria-label", item.text);  // its fieldset's legend names it for the eye; this for the ear
    box.style.width = "100%";
    return el("fieldset", { dataset: { item: item.id } }, legend, box);
  }
  const [low, high] = item.scale, [lowest, highest] = item.anchors ?? ["", ""], points = [];
  for (let value = low; value <= high; value++) {
    const radio = el("input", { type: "radio", name: `item-${item.id}`, id: `item-${item.id}-${value}`, value });
    points.push(el("label", {}, radio, String(value)));
  }
  return el("fieldset", { dataset: { item: item.id } }, legend, el("span", { className: "anchor" }, lowest), ...points,
            el("span", { className: "anchor" }, highest));
}

async function submitAnswers() {
  const { studyId, userId, label, items } = state.sheet, answers = {};
  for (const item of items) {
    if (item.free_text) {
      const text = $(`item-${item.id}`).value;
      if (text.trim()) answers[item.id] = text;
    } else {
      const checked = document.querySelector(`input[name="item-${item.id}"]:checked`);
      if (checked) answers[item.id] = Number(checked.value);
    }
  }
  try {
    await api("POST", `/api/studies/${studyId}/participants/${userId}/answers`, { label, answers });
  } catch (error) { $("study-sheet-error").textContent = error.message; return; }
  hideQuestionnaire();
  try {
    await selectStudy(studyId);
    studyMessage(`answers for condition ${label} saved`);
  } catch (error) { studyMessage(error.message); }
  focusOn("study-message");  // the questionnaire is gone
}
