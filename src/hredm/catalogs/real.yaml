# The paper's real-robot behavior set: Table 5, experiment 2(b) (six behaviors of a mobile manipulator).
# `execution` is what the robot does once the user accepts (skills: hredm.execution.skills).
name: real
description: Six everyday behaviors of a mobile manipulator serving a user at home.
source: "HREDM (IEEE Access 2024), Table 5, experiment 2(b)"
behaviors:
  - id: staying_away_temporarily
    name: Staying away temporarily
    proposal: Would you like me to give you some space for a while?
    execution:
      - speak: I will give you some space.
      - keep_distance: {from: user_seat, distance: 2.5}
      - wait: 30
  - id: eating_snacks
    name: Eating snacks
    proposal: Would you like a snack?
    execution:
      - fetch: {item: snack, from: kitchen, to: user_seat}
  - id: drinking_water
    name: Drinking water
    proposal: Would you like some water?
    execution:
      - fetch: {item: water, from: kitchen, to: user_seat}
  - id: going_out_for_a_walk
    name: Going out for a walk
    proposal: Shall I open the door so you can go out for a walk?
    execution:
      - navigate: door
      - speak: The door is open. Enjoy your walk.
  - id: comforting
    name: Comforting
    proposal: Would you like me to stay with you for a moment?
    execution:
      - keep_distance: {from: user_seat, distance: 0.8}
      - speak: I am here with you. Everything will be all right.
  - id: playing_music
    name: Playing music
    proposal: Shall I play some music for you?
    execution:
      - speak: Here is some music for you.
      - play_audio: {name: music, seconds: 30}
