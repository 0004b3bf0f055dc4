# The paper's simulation behavior set: Table 5, experiment 2(a) (seven activities of daily needs).
# Each activity has one place in the simulated house (Fig. 7); `execution` is filled in by the execution layer.
name: simulation
description: Seven activities of daily needs for a person with disabilities, one place each in the house.
source: "HREDM (IEEE Access 2024), Table 5, experiment 2(a)"
behaviors:
  - id: eating
    name: Eating
    proposal: Would you like something to eat?
    execution: null
  - id: cleaning_personal_hygiene
    name: Cleaning personal hygiene
    proposal: Would you like me to help you freshen up in the bathroom?
    execution: null
  - id: rehabilitation
    name: Rehabilitation
    proposal: Shall we do some rehabilitation exercises together?
    execution: null
  - id: psychological_counseling
    name: Psychological counseling
    proposal: Would you like to talk about how you feel?
    execution: null
  - id: active_social_interaction
    name: Active social interaction
    proposal: Would you like to spend some time with others in the living room?
    execution: null
  - id: physical_condition_assessment
    name: Physical condition assessment
    proposal: Shall I check how you are feeling physically today?
    execution: null
  - id: career_training
    name: Career training
    proposal: Would you like to work on your career training for a while?
    execution: null
