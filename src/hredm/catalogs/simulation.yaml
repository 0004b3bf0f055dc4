# The paper's simulation behavior set: Table 5, experiment 2(a) (seven activities of daily needs).
# Each activity has one place in the simulated house (Fig. 7); `execution` is what the robot does once the user
# accepts (skills: hredm.execution.skills).
name: simulation
description: Seven activities of daily needs for a person with disabilities, one place each in the house.
source: "HREDM (IEEE Access 2024), Table 5, experiment 2(a)"
behaviors:
  - id: eating
    name: Eating
    proposal: Would you like something to eat?
    execution:
      - navigate: dining_table
      - speak: Your meal is ready at the dining table.
  - id: cleaning_personal_hygiene
    name: Cleaning personal hygiene
    proposal: Would you like me to help you freshen up in the bathroom?
    execution:
      - navigate: bathroom
      - speak: The bathroom is ready. Tell me if you need a hand.
  - id: rehabilitation
    name: Rehabilitation
    proposal: Shall we do some rehabilitation exercises together?
    execution:
      - navigate: rehabilitation_area
      - speak: Let us start with some gentle exercises.
  - id: psychological_counseling
    name: Psychological counseling
    proposal: Would you like to talk about how you feel?
    execution:
      - navigate: counselling_corner
      - speak: I am here to listen whenever you are ready.
  - id: active_social_interaction
    name: Active social interaction
    proposal: Would you like to spend some time with others in the living room?
    execution:
      - navigate: living_room
      - speak: Your friends are in the living room. Come and join them.
  - id: physical_condition_assessment
    name: Physical condition assessment
    proposal: Shall I check how you are feeling physically today?
    execution:
      - navigate: assessment_station
      - speak: The assessment station is ready for a quick check.
  - id: career_training
    name: Career training
    proposal: Would you like to work on your career training for a while?
    execution:
      - navigate: study
      - speak: Your training material is ready in the study.
