"""The whole loop on embedded defaults: a simulated user of a preset in the simulated house, SQLite memory.

Used by ``hredm demo``: the paper's offline training gives the robot its first Q-table (Fig. 6), then the robot
serves the simulated user online (Fig. 14): it proposes, the user answers, accepted behaviors are driven to in
the house, the next emotion is the reward, and the user's table learns and is remembered.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hredm.catalogs import Catalog
from hredm.decision.qtable import QTable
from hredm.decision.users import UserModel
from hredm.emotions import EMOTIONS, GOAL, Emotion
from hredm.execution.house import House
from hredm.execution.render import EpisodeRecorder
from hredm.execution.speech import LogSpeaker
from hredm.interaction.channels import FaceShowingUser, SimulatedUser
from hredm.interaction.engine import InteractionEngine, LoopConfig, UserChannel
from hredm.interaction.robots import HouseRobot
from hredm.memory.store import Interaction, Memory


@dataclass
class LoopDemo:
    """What the demo's loop did."""

    user_id: str
    episodes: list[list[Interaction]] = field(default_factory=list)
    events: Counter[str] = field(default_factory=Counter)
    recognised: tuple[int, int] | None = None  # (correct, shown) with --faces

    @property
    def interactions(self) -> list[Interaction]:
        return [i for episode in self.episodes for i in episode]

    def summary(self) -> dict[str, Any]:
        records = self.interactions
        happy = sum(1 for e in self.episodes if e and e[-1].emotion_after == GOAL.label)
        return {
            "user_id": self.user_id,
            "episodes": len(self.episodes),
            "episodes_reaching_happiness": happy,
            "interactions": len(records),
            "accepted": sum(r.accepted for r in records),
            "declined": sum(not r.accepted for r in records),
            "executed": sum(r.executed for r in records),
            "mean_reward": round(float(np.mean([r.reward for r in records if r.reward is not None] or [0.0])), 4),
            "uncertain_waits": self.events["waiting"],
            "recognised": None
            if self.recognised is None
            else {"correct": self.recognised[0], "shown": self.recognised[1]},
        }


def run_loop_demo(
    memory: Memory,
    catalog: Catalog,
    house: House,
    user: UserModel,
    start_table: QTable,
    episodes: int,
    rng: np.random.Generator,
    gif: Path | None = None,
    faces: dict[Emotion, list[np.ndarray]] | None = None,
    recognizer: Any = None,
    on_interaction: Callable[[int, Interaction], None] | None = None,
) -> LoopDemo:
    """Serve a simulated user for ``episodes`` episodes (each until happiness, at most 30 interactions).

    The first episode is recorded as an animated GIF at ``gif`` (and its last frame as a PNG beside it).
    """
    person = memory.create_user(f"simulated {user.name}")
    memory.save_model(person.id, start_table)
    simulated = SimulatedUser(user, catalog, rng)
    channel: UserChannel = simulated
    if faces is not None:
        channel = FaceShowingUser(simulated, faces, recognizer, rng)
    speaker = LogSpeaker()
    robot = HouseRobot(house, catalog, speaker)
    recorder = EpisodeRecorder(house, robot.robot) if gif is not None else None
    result = LoopDemo(person.id)
    label = [""]

    def on_event(event: dict[str, Any]) -> None:
        result.events[event["type"]] += 1
        if event["type"] == "proposal":
            label[0] = f"{event['emotion']} -> {event['name']}"

    if recorder is not None:
        watched = recorder
        robot.on_feedback = lambda _: watched.capture(label[0])
    engine = InteractionEngine(
        memory, person.id, catalog, channel, robot, speaker, config=LoopConfig(), rng=rng, on_event=on_event
    )
    try:
        for episode in range(episodes):
            done = engine.run(30, until_happy=True)
            result.episodes.append(done)
            if on_interaction is not None:
                for record in done:
                    on_interaction(episode, record)
            if recorder is not None and gif is not None and episode == 0:
                recorder.capture(force=True)
                recorder.save(gif, gif.with_suffix(".png"))
                recorder.close()
                robot.on_feedback, recorder = None, None
    finally:
        engine.close()
    if isinstance(channel, FaceShowingUser):
        result.recognised = (channel.correct, channel.shown)
    return result


def faces_by_emotion(root: Path, per_emotion: int, rng: np.random.Generator) -> dict[Emotion, list[np.ndarray]]:
    """Up to ``per_emotion`` face crops per emotion from an image-folder set (``root/<class>/<image>``)."""
    from hredm.recognition.data import load_image_folder

    data = load_image_folder(root, 64, dedupe=False)
    faces = {}
    for emotion in EMOTIONS:
        indices = np.flatnonzero(data.labels == int(emotion))
        chosen = rng.permutation(indices)[:per_emotion]
        faces[emotion] = [data.images[i] for i in chosen]
    return faces
