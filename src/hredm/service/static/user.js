// The user view: opened from the console's "Open the user view" link, with #session=ID&token=… in its fragment.
"use strict";

const params = new URLSearchParams(location.hash.slice(1));
const view = { socket: null, session: Number(params.get("session")), token: params.get("token") ?? "" };
const byId = (id) => document.getElementById(id);

function status(text) { byId("user-status").textContent = text; }

function send(command) {
  if (view.socket && view.socket.readyState === WebSocket.OPEN) view.socket.send(JSON.stringify(command));
}

async function open() {
  if (!view.session) { status("Open this view from the console (it needs the session)."); return; }
  const response = await fetch(`/api/sessions/${view.session}/ticket`, {
    method: "POST", headers: { "Authorization": `Bearer ${view.token}` } });
  if (!response.ok) { status(`Cannot join session ${view.session} (${response.status}).`); return; }
  const { ticket } = await response.json();
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  view.socket = new WebSocket(`${scheme}://${location.host}/api/sessions/${view.session}/ws?ticket=${encodeURIComponent(ticket)}`);
  view.socket.onmessage = (message) => handle(JSON.parse(message.data));
  view.socket.onclose = () => status("The session ended.");
}

function handle(event) {
  switch (event.type) {
    case "hello": Answering.setSettings(event.answering ?? null); status("Connected."); break;
    case "proposal": Answering.show(event); break;
    case "consent": Answering.hide(event.consent === "accepted" ? "You said yes." : "You said no."); break;
    case "answer_time": Answering.timeLeft(event); break;
    case "ask_again": status("Please say yes or no."); Answering.announce("Please say yes or no."); break;
    case "outcome": status(`The robot: ${event.result}.`); break;
    case "error": status(event.detail); break;
  }
}

async function toggleMic() {
  if (Answering.micOn) Answering.stopMic();
  else {
    try { await Answering.startMic((buffer) => {
      if (view.socket?.readyState !== WebSocket.OPEN) return false;
      view.socket.send(buffer);
      return true;
    }); }
    catch (error) { status(`No microphone: ${error.message}`); }
  }
  byId("mic").setAttribute("aria-pressed", String(Answering.micOn));
  byId("mic").textContent = Answering.micOn ? "Microphone on" : "Microphone off";
}

window.addEventListener("DOMContentLoaded", () => {
  Answering.attach(send);
  byId("accept").onclick = () => Answering.reply(true);
  byId("decline").onclick = () => Answering.reply(false);
  byId("more-time").onclick = () => Answering.moreTime();
  byId("mic").onclick = toggleMic;
  document.addEventListener("keydown", Answering.onKey);
  open().catch((error) => status(error.message));
});
