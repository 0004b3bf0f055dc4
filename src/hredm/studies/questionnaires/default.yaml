# The questionnaire shown after each condition of a study (hredm's default).
# - satisfaction: the paper's item (Figs. 15-16), 5 points.
# - Godspeed III (likeability) and IV (perceived intelligence): Bartneck, Kulic, Croft & Zoghbi (2009),
#   "Measurement instruments for the anthropomorphism, animacy, likeability, perceived intelligence, and perceived
#   safety of robots", International Journal of Social Robotics 1(1): 5-point semantic differentials.
# - comment: free text.
name: hredm-default
version: 1
items:
  - id: satisfaction
    text: How satisfied are you with the robot's choices of behavior?
    scale: [1, 5]
    anchors: [very dissatisfied, very satisfied]
  - {id: like_1, text: "Dislike ... Like", scale: [1, 5], anchors: [Dislike, Like], group: likeability}
  - {id: like_2, text: "Unfriendly ... Friendly", scale: [1, 5], anchors: [Unfriendly, Friendly], group: likeability}
  - {id: like_3, text: "Unkind ... Kind", scale: [1, 5], anchors: [Unkind, Kind], group: likeability}
  - {id: like_4, text: "Unpleasant ... Pleasant", scale: [1, 5], anchors: [Unpleasant, Pleasant], group: likeability}
  - {id: like_5, text: "Awful ... Nice", scale: [1, 5], anchors: [Awful, Nice], group: likeability}
  - {id: intel_1, text: "Incompetent ... Competent", scale: [1, 5], anchors: [Incompetent, Competent], group: perceived_intelligence}
  - {id: intel_2, text: "Ignorant ... Knowledgeable", scale: [1, 5], anchors: [Ignorant, Knowledgeable], group: perceived_intelligence}
  - {id: intel_3, text: "Irresponsible ... Responsible", scale: [1, 5], anchors: [Irresponsible, Responsible], group: perceived_intelligence}
  - {id: intel_4, text: "Unintelligent ... Intelligent", scale: [1, 5], anchors: [Unintelligent, Intelligent], group: perceived_intelligence}
  - {id: intel_5, text: "Foolish ... Sensible", scale: [1, 5], anchors: [Foolish, Sensible], group: perceived_intelligence}
  - id: comment
    text: Anything you want to tell us about this robot?
    free_text: 2000
    required: false
