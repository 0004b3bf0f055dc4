// Answering a proposal, shared by the operator's console and the user view: the proposal in words, large Yes and
// No, the countdown, more time, keyboard shortcuts (Y and N), the user's switch keys, and the microphone.
"use strict";

const Answering = (() => {
  const KEY_NAMES = { " ": "Space" };  // KeyboardEvent.key as the user's settings name it
  const answer = { proposal: null, settings: null, deadline: null, timer: null, send: null, warned: false,
                   mic: null, micContext: null, micNode: null, onChange: () => {} };
  const $ = (id) => document.getElementById(id);

  /** Where answers go: ``send(object)`` writes a command on the session socket. */
  function attach(send, onChange) { answer.send = send; answer.onChange = onChange ?? (() => {}); }

  function setSettings(settings) {
    answer.settings = settings;
    const channels = settings ? settings.channels : [];
    const hint = $("answer-channels");
    if (hint) {
      const ways = { nod: "a nod (yes) or a head shake (no)", voice: "saying yes or no",
                     switch: `the switch (${(settings?.switch_yes ?? []).join(" or ")})`,
                     buttons: "the Yes and No buttons, or the Y and N keys" };
      hint.textContent = channels.length ? `Answer by ${channels.map((c) => ways[c]).join(", ")}. No answer in time is no.` : "";
    }
    for (const id of ["accept", "decline"]) {
      const button = $(id);
      if (button) button.hidden = !!settings && !channels.includes("buttons");
    }
    const mic = $("mic");
    if (mic) mic.hidden = !!settings && !channels.includes("voice");
  }

  function announce(text) {
    const region = $("announce");
    if (!region) return;
    region.textContent = "";
    setTimeout(() => { region.textContent = text; }, 50);  // a change, even for the same words twice
  }

  function show(event) {
    answer.proposal = event.id;
    answer.warned = false;
    $("proposal-text").textContent = event.text;
    for (const id of ["accept", "decline", "more-time"]) { const b = $(id); if (b) b.disabled = false; }
    startCountdown(event.answer_seconds ?? 20);
    announce(`The robot asks: ${event.text}`);
    if ("speechSynthesis" in window) speechSynthesis.speak(new SpeechSynthesisUtterance(event.text));
    const accept = $("accept");
    (accept && !accept.hidden ? accept : $("proposal-text")).focus();
    answer.onChange();
  }

  function hide(text) {
    answer.proposal = null;
    $("proposal-text").textContent = text;
    for (const id of ["accept", "decline", "more-time"]) { const b = $(id); if (b) b.disabled = true; }
    stopCountdown();
    announce(text);
    $("proposal-text").focus();  // focus stays in the proposal area, not on a disabled button or the page
    answer.onChange();
  }

  function startCountdown(seconds) {
    answer.deadline = Date.now() + seconds * 1000;
    clearInterval(answer.timer);
    answer.timer = setInterval(tick, 250);
    tick();
  }

  function stopCountdown() {
    clearInterval(answer.timer);
    answer.deadline = null;
    const countdown = $("countdown");
    if (countdown) countdown.textContent = "";
  }

  function tick() {
    const countdown = $("countdown");
    if (!countdown || answer.deadline === null) return;
    const left = Math.max(0, Math.ceil((answer.deadline - Date.now()) / 1000));
    countdown.textContent = `${left} s left to answer`;
    if (left <= 10 && left > 0 && !answer.warned) { answer.warned = true; announce(`${left} seconds left to answer`); }
  }

  /** The service's word on the time left (after more time, or when it asks again). */
  function timeLeft(event) {
    if (event.proposal !== answer.proposal) return;
    answer.warned = false;
    startCountdown(event.seconds_left);
  }

  function reply(accept) {
    if (answer.proposal === null || !answer.send) return;
    answer.send({ type: "consent", accept, proposal: answer.proposal });
  }

  function moreTime() {
    if (answer.proposal === null || !answer.send) return;
    answer.send({ type: "extend", seconds: 30, proposal: answer.proposal });
  }

  /** Y and N answer (the buttons' channel); the user's switch keys press the switch. Both only while asked. */
  function onKey(event) {
    if (answer.proposal === null || event.repeat || event.ctrlKey || event.altKey || event.metaKey) return;
    const typing = ["INPUT", "TEXTAREA", "SELECT"].includes(event.target?.tagName);
    const name = KEY_NAMES[event.key] ?? event.key;
    const channels = answer.settings?.channels ?? ["buttons"];
    const switchKeys = [...(answer.settings?.switch_yes ?? []), ...(answer.settings?.switch_no ?? [])];
    if (channels.includes("switch") && switchKeys.includes(name) && !typing) {
      event.preventDefault();  // the switch, not a click on whatever has focus
      answer.send({ type: "switch", key: name, proposal: answer.proposal });
      return;
    }
    if (typing || !channels.includes("buttons")) return;
    if (name === "y" || name === "Y") { event.preventDefault(); reply(true); }
    if (name === "n" || name === "N") { event.preventDefault(); reply(false); }
  }

  // -- the microphone: 16 kHz mono 16-bit PCM, a quarter second a message, tagged "PCM0" for the first after the
  // microphone started (or after audio that could not be sent) and "PCM1" after it: one continuous stream (the
  // service dates speech by the audio before it); "PCM2" for what it hears while the browser itself speaks.
  // sendBinary says whether it sent the message.

  async function startMic(sendBinary) {
    if (answer.mic) return;
    answer.mic = await navigator.mediaDevices.getUserMedia({
      audio: { channelCount: 1, echoCancellation: true, noiseSuppression: true } });
    const context = new AudioContext({ sampleRate: 16000 });
    const source = context.createMediaStreamSource(answer.mic);
    const node = context.createScriptProcessor(4096, 1, 1);
    let first = true;
    node.onaudioprocess = (e) => {
      // The robot's own voice is not the user's answer: what is heard while the browser speaks is marked so (the
      // service hears it as silence, and as lost audio where it held sound: a "not" may have been said over it).
      const speaking = "speechSynthesis" in window && speechSynthesis.speaking;
      const input = e.inputBuffer.getChannelData(0);
      const out = new DataView(new ArrayBuffer(4 + 2 * input.length));
      const tag = first ? 48 : speaking ? 50 : 49;  // "PCM0", "PCM2", "PCM1"
      [80, 67, 77, tag].forEach((b, i) => out.setUint8(i, b));
      for (let i = 0; i < input.length; i++) {
        out.setInt16(4 + 2 * i, Math.max(-32768, Math.min(32767, Math.round(input[i] * 32767))), true);
      }
      // audio that could not be sent leaves a gap: the next message starts a new stream (found by a hostile review)
      first = sendBinary(out.buffer) !== true;
    };
    source.connect(node); node.connect(context.destination);
    answer.micContext = context; answer.micNode = node;
  }

  function stopMic() {
    if (answer.micNode) answer.micNode.disconnect();
    if (answer.micContext) answer.micContext.close();
    if (answer.mic) for (const track of answer.mic.getTracks()) track.stop();
    answer.mic = answer.micContext = answer.micNode = null;
  }

  return { attach, setSettings, show, hide, timeLeft, reply, moreTime, onKey, announce, startMic, stopMic,
           get proposal() { return answer.proposal; }, get micOn() { return answer.mic !== null; } };
})();
