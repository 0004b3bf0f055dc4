"""The paper's published results, kept as data to compare against (Figs. 9 and 12).

Values are Q(s, a) after training, rows behaviors (catalog order), columns emotions (Table 4 order).
"""

from __future__ import annotations

from hredm.emotions import Emotion

_COLUMNS = (Emotion.ANGER, Emotion.HAPPINESS, Emotion.NEUTRAL, Emotion.SADNESS, Emotion.SURPRISE)

FIG9_QTABLE: dict[str, tuple[float, ...]] = {
    "eating": (-0.010000, -0.001000, 0.107024, -0.014985, -0.001999),
    "cleaning_personal_hygiene": (0.152917, -0.009828, 0.009363, -0.014938, -0.010997),
    "rehabilitation": (-0.010000, -0.014520, -0.001999, -0.018649, 0.133231),
    "psychological_counseling": (-0.010000, -0.009740, 0.009010, 0.177739, -0.01108),
    "active_social_interaction": (-0.009617, 0.128505, -0.001000, -0.014799, -0.010907),
    "physical_condition_assessment": (-0.018788, -0.010387, -0.001229, -0.014985, -0.002898),
    "career_training": (-0.020387, 0.009662, 0.009010, -0.014985, -0.002389),
}
"""Fig. 9: Q-table of the simulation experiment 2(a)."""

FIG12_QTABLE: dict[str, tuple[float, ...]] = {
    "staying_away_temporarily": (0.114784, -0.010090, -0.011817, -0.004134, -0.011987),
    "eating_snacks": (-0.029678, 0.000979, 0.228135, -0.014940, -0.002975),
    "drinking_water": (-0.019990, -0.010189, -0.001000, -0.014985, 0.170904),
    "going_out_for_a_walk": (-0.019990, 0.087821, 0.001999, -0.014985, -0.002997),
    "comforting": (-0.019791, -0.009839, -0.001999, 0.152540, -0.011978),
    "playing_music": (-0.019990, -0.010312, -0.001347, -0.004835, -0.002997),
}
"""Fig. 12: Q-table of the real-robot experiment 2(b)."""

PAPER_QTABLES = {"simulation": FIG9_QTABLE, "real": FIG12_QTABLE}
PAPER_FIGURES = {"simulation": "Fig. 9", "real": "Fig. 12"}


def paper_value(catalog: str, behavior_id: str, emotion: Emotion) -> float:
    """The paper's Q(emotion, behavior) for a shipped catalog."""
    return PAPER_QTABLES[catalog][behavior_id][_COLUMNS.index(emotion)]


def paper_best(catalog: str) -> dict[Emotion, tuple[str, float]]:
    """The paper's argmax behavior per emotion and its Q-value (the learned preference)."""
    table = PAPER_QTABLES[catalog]
    best: dict[Emotion, tuple[str, float]] = {}
    for column, emotion in enumerate(_COLUMNS):
        behavior_id = max(table, key=lambda b: table[b][column])
        best[emotion] = (behavior_id, table[behavior_id][column])
    return best
