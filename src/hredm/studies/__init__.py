"""Studies with real volunteers: designs (counterbalancing, assignment, blinding), questionnaires, analysis."""
