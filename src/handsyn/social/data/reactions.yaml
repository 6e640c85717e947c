# The social robot's reactions: paper 004 Table 1 (gesture -> non-verbal response, verbal response).
# expression: the Table's non-verbal column (happy, moderate, sad, head_nod, head_shake; neutral for none).
# motion: the arm motion (the paper describes body actions only "at a high level"; these choices are ours):
#   handshake (follows the person's hand, holds, shakes, returns), none, or a motion of the library
#   (social/data/motions.yaml: open_arms, wave, point, present; a `motions:` section here adds your own).
# utterance: what the robot says (omit it for a silent reaction; an empty string is an error).
gestures: [be_confident, have_question, object, praise, stop, succeed, shake_hand, weakly_agree,
           call, drink, read, write]
reactions:
  be_confident:  {expression: happy,      motion: open_arms, utterance: "It is great to see you so confident."}
  have_question: {expression: moderate,   motion: open_arms, utterance: "What is your question?"}
  object:        {expression: sad,        motion: none,      utterance: "Why do you disagree?"}
  praise:        {expression: happy,      motion: none,      utterance: "Thank you for your praise."}
  stop:          {expression: moderate,   motion: none,      utterance: "Why do you stop me?"}
  succeed:       {expression: happy,      motion: wave,      utterance: "Well done. You are successful."}
  shake_hand:    {expression: happy,      motion: handshake, utterance: "Nice to meet you."}
  weakly_agree:  {expression: head_nod,   motion: none,      utterance: "OK, we finally reach an agreement."}
  call:          {expression: head_shake, motion: none,      utterance: "Please turn off your phone."}
  drink:         {expression: moderate,   motion: none,      utterance: "You can have a drink. No problem."}
  read:          {expression: moderate,   motion: none,      utterance: "Please, take your time and read it carefully."}
  write:         {expression: moderate,   motion: none,      utterance: "If you need time for taking notes, I can slow my presentation."}
# aliases: a recogniser's label -> the Table 1 gesture whose reaction answers it (our choices; the data sets'
# actions are not the paper's gestures). Labels neither here nor in the table get no reaction (counted).
aliases:
  # UTKinect-Action3D (handsyn.body.skeletons.UTKINECT_ACTIONS)
  wave_hands: shake_hand      # a greeting: the robot greets back and offers its hand
  clap_hands: praise          # applause
  push: stop                  # pushing the robot away
  # MSRAction3D (MSR3D_ACTIONS)
  high_arm_wave: shake_hand
  two_hand_wave: be_confident
  hand_clap: praise
  horizontal_arm_wave: object # waving "no"
  draw_x: object
  draw_tick: succeed
# between reactions: a slow, small, smooth sway of both hands (sum of incommensurate sines; the paper plans
# Perlin noise), so the robot never stands completely still
idle: {amplitude_m: 0.015, period_s: 5.0}
