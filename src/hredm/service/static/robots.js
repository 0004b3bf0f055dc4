"use strict";
// The console's robots panel (loaded after console.js, whose helpers and state it uses): the fleet's named robots,
// whether each is online and driven, and the topic of each one's camera that its "camera on the robot" sessions
// take. Hidden while the service drives no named robots.

function robotsMessage(text, error = false) {
  $("robots-message").textContent = text;
  $("robots-message").className = error ? "error" : "";
}

/** The robots, drawn again. The panel shows once there are robots, and stays (with its Refresh button, which may
 * have the focus) when a refresh finds none. */
async function loadRobots(atConnect = false) {
  const robots = await api("GET", "/api/robots");
  if (atConnect || robots.length) $("robots-panel").hidden = robots.length === 0;
  $("robots").querySelector("tbody").replaceChildren(...robots.map(robotRow));
  if (!atConnect) robotsMessage(robots.length ? `${robots.length} robot(s)` : "no robots: none online or set up");
}

/** One robot's row: its camera topic is edited in place (empty: the service's default, shown as the hint). */
function robotRow(robot) {
  const input = el("input", {
    value: robot.camera_topic_set ? robot.camera_topic : "", placeholder: robot.camera_topic, maxLength: 200,
    autocomplete: "off", spellcheck: false, dataset: { robot: robot.name },
  });
  input.setAttribute("aria-label", `camera topic of ${robot.name} (empty: the service's default)`);
  const save = el("button", { dataset: { robot: robot.name } }, "Save");
  save.setAttribute("aria-label", `save the camera topic of ${robot.name}`);
  save.onclick = () => { if (save.getAttribute("aria-disabled") !== "true") saveCameraTopic(robot.name, input, save); };
  input.onkeydown = (event) => { if (event.key === "Enter") save.click(); };
  return el("tr", { dataset: { robot: robot.name } },
    el("td", {}, robot.name), el("td", {}, robot.online ? "online" : "offline"),
    el("td", {}, robot.session_id != null ? `session ${robot.session_id}` : "free"), el("td", {}, input, " ", save));
}

/** Set the robot's camera topic (the row stays, and the focus with it: the button is only marked busy, never
 * disabled); a refusal leaves the saved one as it was. */
async function saveCameraTopic(name, input, button) {
  const topic = input.value.trim();
  button.setAttribute("aria-disabled", "true");
  try {
    const robot = await api("PUT", `/api/robots/${encodeURIComponent(name)}/camera`, { topic: topic || null });
    input.value = robot.camera_topic_set ? robot.camera_topic : "";
    input.placeholder = robot.camera_topic;
    robotsMessage(robot.camera_topic_set
      ? `${name}: its camera sessions take ${robot.camera_topic}`
      : `${name}: its camera sessions take the service's default, ${robot.camera_topic}`);
  } catch (error) { robotsMessage(`${name}: not saved (${error.message})`, true); }
  finally { button.removeAttribute("aria-disabled"); }
}
