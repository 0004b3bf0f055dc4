# The paper's real-robot behavior set: Table 5, experiment 2(b) (six behaviors of a mobile manipulator).
# `execution` is filled in by the execution layer.
name: real
description: Six everyday behaviors of a mobile manipulator serving a user at home.
source: "HREDM (IEEE Access 2024), Table 5, experiment 2(b)"
behaviors:
  - id: staying_away_temporarily
    name: Staying away temporarily
    proposal: Would you like me to give you some space for a while?
    execution: null
  - id: eating_snacks
    name: Eating snacks
    proposal: Would you like a snack?
    execution: null
  - id: drinking_water
    name: Drinking water
    proposal: Would you like some water?
    execution: null
  - id: going_out_for_a_walk
    name: Going out for a walk
    proposal: Shall I open the door so you can go out for a walk?
    execution: null
  - id: comforting
    name: Comforting
    proposal: Would you like me to stay with you for a moment?
    execution: null
  - id: playing_music
    name: Playing music
    proposal: Shall I play some music for you?
    execution: null
