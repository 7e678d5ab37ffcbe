/*  The default knowledge base: the paper's language, sensor rules and
    recovery rules, in the paper's notation.

    This file is not a module: kb_rulebase reads it clause by clause, the
    same way it reads rules that users add, and files each clause under its
    kind (instruction, prec, post, sensor_rule, recovery_rule, knowing_that,
    anticipated, compound_action, robot_command, sensed_attribute).

    Places are frame names or xyz(X,Y,Z); lengths in metres. Conditions
    are model facts (`clear_hand`, `arm = F`), `not C`, comparisons whose
    sides kb_world:value/2 evaluates (numbers, setting names, dist(A, B)),
    or background knowledge (knowing_that/1 and kb_world's predicates).
*/

% ---------------------------------------------------------------------
% The robot language (a subset of AL): how each instruction is written,
% what it needs (prec) and what it does to the model (post).
% ---------------------------------------------------------------------

instruction(move(Frame),          syntax(['MOVE', 'ARM', 'TO', frame(Frame)])).
instruction(move_directly(Frame), syntax(['MOVE', 'ARM', 'TO', frame(Frame), 'DIRECTLY'])).
instruction(open_hand(D),         syntax(['OPEN', 'HAND', 'TO', width(D)])).
instruction(close_hand(D),        syntax(['CLOSE', 'HAND', 'TO', width(D)])).

% MOVE ARM TO frame         prec: -     post: UPD arm = frame
prec(move(_), []).
post(move(Frame), [upd(arm = Frame)]).
prec(move_directly(_), []).
post(move_directly(Frame), [upd(arm = Frame)]).

% OPEN HAND TO d            post: if ObjectHeld then ADD ClearHand,
%                                 DEL ObjectHeld, ObjectSize, ObjectPickedUpAt;
%                                 UPD HandOpening = d
prec(open_hand(_), []).
post(open_hand(D),
     [ if object_held
       then [add(clear_hand), del(object_held), del(object_size = _),
             del(object_picked_up_at = _)],
       upd(hand_opening = D)
     ]).

% CLOSE HAND TO d           prec: ClearHand
%                           post: UPD HandOpening = d;
%                                 if TouchSensorTriggered then ADD ObjectHeld,
%                                 ObjectSize = d, ObjectPickedUpAt = Arm;
%                                 DEL ClearHand
% "TouchSensorTriggered" is what the sensor rules conclude after the
% instruction: sensed(object_held). Beyond the paper, a grasp that finds
% nothing records where it missed, so that recovery does not try there again.
prec(close_hand(_), [clear_hand]).
post(close_hand(D),
     [ upd(hand_opening = D),
       if sensed(object_held)
       then [add(object_held), upd(object_size = D),
             upd(object_picked_up_at = Arm), del(clear_hand),
             del(grasp_missed_at = _)]
       else [upd(grasp_missed_at = Arm), del(object_picked_up_at = _)]
     ]) :-
    holds(arm = Arm).

% How the expected model resolves a condition that only the sensors can
% settle: the hand is expected to find a part where the feeder holds one.
anticipated(sensed(object_held)) :-
    holds(clear_hand),
    holds(arm = Arm),
    (   part_expected_at(Arm)
    ->  true
    ;   part_seen_at(Arm)         % the part sensor sees one there
    ).

% The facts that sensors decide, and that the monitor therefore compares
% between ExpectedModel and CurrentModel. The others (object_size,
% object_picked_up_at, ...) are remembered, not sensed.
sensed_attribute(arm).
sensed_attribute(hand_opening).
sensed_attribute(object_held).
sensed_attribute(clear_hand).

% What is watched while an instruction runs (the facts it does not change
% must keep holding). The hand opening is not: finger pads flex as the arm
% accelerates; a part that really slips shows as object_held lost.
watched_during(arm).
watched_during(object_held).
watched_during(clear_hand).

% Continuous values are the same within a tolerance (kb_settings).
tolerance(arm, arm_position_tolerance).
tolerance(hand_opening, hand_opening_tolerance).

% What the robot does for each primitive instruction.
robot_command(move(F),          _{op: move, target: [X, Y, Z], directly: @(false)}) :- position(F, xyz(X, Y, Z)).
robot_command(move_directly(F), _{op: move, target: [X, Y, Z], directly: @(true)})  :- position(F, xyz(X, Y, Z)).
robot_command(open_hand(D),     _{op: hand, width: D, grip: @(false)}).
robot_command(close_hand(D),    _{op: hand, width: D, grip: @(true)}).

% ---------------------------------------------------------------------
% Sensor rules: if D.. then C
% Raw readings are finger_touch(left|right), gripper_width(W),
% gripper_target(W), arm_position(xyz(..)), part_seen(Part, xyz(..)).
% Rules are applied in order; a conclusion can be used by later rules.
% ---------------------------------------------------------------------

sensor_rule(arm_place,
    if [arm_position(P), arm_place(P, Place)] then arm = Place).
sensor_rule(hand_opening,
    if [gripper_width(W), Opening is round(W * 10000) / 10000] then hand_opening = Opening).

% The fingers stopped short of where they were driven: something is
% between them. This is how the gripper width cross-checks the touch sensors.
sensor_rule(fingers_stalled,
    if [gripper_width(W), gripper_target(T), W > T + stall_margin] then fingers_stalled).
sensor_rule(touch,
    if [finger_touch(left), finger_touch(right)] then touch_sensor_triggered).

% if FingerTouchSensorTriggered then ObjectHeld  (unless the hand is wide
% open: then nothing can be between the fingers, whatever they report)
sensor_rule(touch_held,
    if [touch_sensor_triggered, gripper_width(W), W < max_hand_opening - stall_margin]
    then object_held).
% The touch sensors may fail: stalled fingers alone also mean a held object.
sensor_rule(width_held,
    if [fingers_stalled, not touch_sensor_triggered] then object_held).
sensor_rule(touch_sensor_suspect,
    if [fingers_stalled, not touch_sensor_triggered] then touch_sensor_suspect).
% if not FingerTouchSensorTriggered then ClearHand
sensor_rule(clear_hand,
    if [not object_held] then clear_hand).

% The part sensor (a camera above the table) reports each part's pose; a
% part standing upright is one the hand can grasp.
sensor_rule(part_seen,
    if [part_pose(Part, P, Tilt), Tilt < part_upright_tilt] then part_seen(Part, P)).

% The arm is at the declared frame it is nearest to, when within
% arm_position_tolerance of it; elsewhere it is at its position.
knowing_that(arm_place(P, Frame)) :-
    findall(D-F, (frame(F), dist(P, F, D)), Pairs),
    msort(Pairs, [D0-Frame|_]),
    value(arm_position_tolerance, Tol),
    D0 =< Tol, !.
knowing_that(arm_place(P, Place)) :-
    normal_place(P, Place).

% ---------------------------------------------------------------------
% Recovery rules: to obtain G.. when S.. do R..
% Rules users add are tried first, then these in this order; the first
% whose goals meet a missing fact, whose conditions hold and whose actions
% can be planned is used. Besides instructions, actions may be
% compute(K) (knowing that), revise(Fact) (correct the model), a compound
% action, resume(retry | next | at(Label)) and stop(Reason).
% ---------------------------------------------------------------------

% The part was knocked out of place before the grasp, and the part sensor
% can see where it went: grasp it there.
recovery_rule(regrasp_displaced,
    to_obtain [object_held]
    when [clear_hand, grasp_missed_at = Spot, part_near(Spot, P)]
    do [compute(object_size(S)), grab_object(P, S)]).

% If the object is lost during the movement:
%   to obtain ObjectHeld when ClearHand
%   do Compute NextPickUp; GrabObject(NextPickUp, ObjectSize)
recovery_rule(regrasp_next,
    to_obtain [object_held]
    when [clear_hand]
    do [compute(next_pickup(P)), compute(object_size(S)), grab_object(P, S)]).

% If the arm is not in the right place:
%   to obtain Arm = Frame2 when Arm = Frame1, Dist(Arm, Frame2) < 5
%   do MOVE ARM TO frame2 DIRECTLY
recovery_rule(arm_small_error,
    to_obtain [arm = Frame2]
    when [arm = Frame1, dist(Frame1, Frame2) < small_arm_error]
    do [move_directly(Frame2)]).
%   ... Dist(Arm, Frame2) > 5  do MOVE ARM TO frame2
recovery_rule(arm_large_error,
    to_obtain [arm = Frame2]
    when [arm = Frame1, dist(Frame1, Frame2) >= small_arm_error]
    do [move(Frame2)]).

% If the hand is too closed:
%   to obtain HandOpening = ObjectSize when HandOpening < ObjectSize
%   do OPEN HAND TO ObjectSize
% (with an empty hand: a held part that feels smaller is the next rule's case)
recovery_rule(hand_too_closed,
    to_obtain [hand_opening = Opening]
    when [clear_hand, hand_opening = Now, Now < Opening]
    do [open_hand(Opening)]).

% The part held is not the declared size, but close to it: it is the part,
% a little bigger or smaller ("a minimal variation in size of one part").
% Nothing needs doing in the world; the model learns the real size.
recovery_rule(part_size_varies,
    to_obtain [hand_opening = Opening]
    when [object_held, hand_opening = Now, abs(Now - Opening) =< part_size_tolerance]
    do [revise(object_size = Now), revise(hand_opening = Now)]).

% ---------------------------------------------------------------------
% "Knowing that": background knowledge the recovery rules use.
% ---------------------------------------------------------------------

% if ObjectPickedUpAt = X then NextPickUp = X + d
knowing_that(next_pickup(X + D)) :-
    holds(object_picked_up_at = X),
    feeder_pitch(D),
    feeder_slot(X + D).
% After a grasp that found nothing, the next part is one pitch further on.
knowing_that(next_pickup(X + D)) :-
    holds(grasp_missed_at = X),
    feeder_pitch(D),
    feeder_slot(X + D).

knowing_that(object_size(S)) :-
    (   holds(object_size = S)
    ->  true
    ;   feeder_part_size(S)
    ).

% GrabObject(P, S): rise clear of the parts, open wider than the part,
% come down on it, grip, lift.
compound_action(grab_object(P, S), Steps) :-
    holds(arm = Arm),
    (   position(Arm, xyz(_, _, Z)), value(safe_height, H), Z >= H
    ->  Rise = []
    ;   lift_point(Arm, Up), Rise = [move_directly(Up)]
    ),
    value(min(S + grasp_clearance, max_hand_opening), W),
    approach_point(P, Above),
    append(Rise, [open_hand(W), move(Above), move_directly(P), close_hand(S),
                  move_directly(Above)], Steps).

% ---------------------------------------------------------------------
% How facts are said to a user (why a run stopped, in words).
% ---------------------------------------------------------------------

wording(object_held, ["the hand holds a part"]).
wording(not object_held, ["the hand holds nothing"]).
wording(clear_hand, ["the hand is empty"]).
wording(not clear_hand, ["the hand is not empty"]).
wording(arm = F, ["the arm is at ", F]).
wording(hand_opening = W, ["the hand is open ", W, " m"]).
wording(object_size = S, ["the part held is ", S, " m"]).
wording(object_picked_up_at = P, ["the part was picked up at ", P]).
wording(grasp_missed_at = P, ["a grasp found nothing at ", P]).
wording(fingers_stalled, ["the fingers stopped short of closing"]).
wording(touch_sensor_triggered, ["both touch sensors feel something"]).
wording(touch_sensor_suspect, ["the touch sensors disagree with the fingers"]).
wording(part_seen(P, At), ["the camera sees ", P, " at ", At]).
wording(next_pickup(_), ["there is a next part to pick up in the feeder"]).
wording(object_size(_), ["the size of the part is known"]).
wording(part_near(Spot, _), ["the camera sees a part near ", Spot]).
