:- begin_tests(kb_recovery).
:- use_module(recovery).
:- use_module(world).
:- use_module(rulebase).
:- use_module(ops, [op(_, _, _)]).
:- use_module(library(lists), [last/2]).

setup :-
    declare_world(r_rec, [ robot([max_hand_opening = 0.08]), frame(park, xyz(0.3, 0, 0.4)), part(cube, 0.05),
                           feeder(pickup, cube, xyz(0.45, -0.2, 0.025), xyz(0.1, 0, 0), 3),
                           frame(place, xyz(0.45, 0.25, 0.036)) ]).
cleanup :- forget_world(r_rec).

plan(Goals, Current, Rule, Steps, Proof) :-
    plan_recovery(r_rec, Goals, Current, [], plan(_, Steps, _, Proof)),
    Rule = Proof.rule.

% Example 1: the object lost during a movement.
test(object_lost_regrasp_next, [setup(setup), cleanup(cleanup)]) :-
    plan([object_held], [arm = xyz(0.45, 0, 0.2), hand_opening = 0.04, clear_hand,
                         object_size = 0.05, object_picked_up_at = pickup], Rule, Steps, Proof),
    Rule == regrasp_next,
    Proof.bindings.'P' == "pickup + xyz(0.1, 0, 0)",
    Proof.bindings.'S' == "0.05",
    Steps = [open_hand(0.075), move(xyz(0.55, -0.2, 0.145)), move_directly(xyz(0.55, -0.2, 0.025)),
             close_hand(0.05), move_directly(xyz(0.55, -0.2, 0.145))].
test(no_next_part_no_plan, [setup(setup), cleanup(cleanup), fail]) :-
    plan([object_held], [arm = xyz(0.45, 0, 0.2), clear_hand, object_size = 0.05,
                         object_picked_up_at = pickup + xyz(0.2, 0, 0)], _, _, _).
test(a_missed_grasp_tries_the_next_slot, [setup(setup), cleanup(cleanup)]) :-
    plan([object_held], [arm = pickup, hand_opening = 0.04, clear_hand,
                         grasp_missed_at = pickup], Rule, Steps, _),
    Rule == regrasp_next,
    Steps = [move_directly(xyz(0.45, -0.2, 0.12))|_].
test(a_displaced_part_seen_nearby_is_grasped_there, [setup(setup), cleanup(cleanup)]) :-
    plan([object_held], [arm = pickup, clear_hand, grasp_missed_at = pickup,
                         part_seen(cube1, xyz(0.49, -0.2, 0.025))], Rule, Steps, _),
    Rule == regrasp_displaced,
    memberchk(move_directly(xyz(0.49, -0.2, 0.025)), Steps).
% Example 2: the arm not in the right place.
test(small_arm_error_direct_move, [setup(setup), cleanup(cleanup), true(Rule-Steps == arm_small_error-[move_directly(place)])]) :-
    plan([arm = place], [arm = xyz(0.458, 0.25, 0.036), clear_hand], Rule, Steps, _).
test(large_arm_error_full_move, [setup(setup), cleanup(cleanup), true(Rule-Steps == arm_large_error-[move(place)])]) :-
    plan([arm = place], [arm = xyz(0.5, 0.25, 0.036), clear_hand], Rule, Steps, _).
% Example 3: the hand too closed.
test(hand_too_closed, [setup(setup), cleanup(cleanup), true(Rule-Steps == hand_too_closed-[open_hand(0.08)])]) :-
    plan([hand_opening = 0.08], [arm = pickup, clear_hand, hand_opening = 0.05], Rule, Steps, _).
test(part_size_varies_revises_the_model, [setup(setup), cleanup(cleanup)]) :-
    plan([hand_opening = 0.05], [arm = pickup, object_held, hand_opening = 0.056], Rule, Steps, _),
    Rule == part_size_varies,
    Steps == [revise(object_size = 0.056), revise(hand_opening = 0.056)].
test(a_part_held_turned_revises_the_opening, [setup(setup), cleanup(cleanup)]) :-
    % a 5 cm cube held across its diagonal: about 7 cm between the fingers
    plan([hand_opening = 0.05], [arm = pickup, object_held, hand_opening = 0.0702], Rule, Steps, _),
    Rule == part_held_turned,
    Steps == [revise(hand_opening = 0.0702)].
test(wider_than_any_turn_is_no_part_held_turned, [setup(setup), cleanup(cleanup)]) :-
    \+ plan([hand_opening = 0.05], [arm = pickup, object_held, hand_opening = 0.09], _, _, _).
test(failed_plans_are_not_tried_again, [setup(setup), cleanup(cleanup), fail]) :-
    plan_recovery(r_rec, [arm = place], [arm = xyz(0.458, 0.25, 0.036)],
                  [[move_directly(place)]], plan(_, [move_directly(place)], _, _)).

% Chaining: an action whose precondition fails makes it a goal.
chain_rules(Ids) :-
    add_rules_text("recovery_rule(t_close, to_obtain [object_held] when [stuck_hand] do [close_hand(0.05)]).
                    recovery_rule(t_open, to_obtain [clear_hand] when [stuck_hand] do [open_hand(0.08)]).
                    recovery_rule(t_free, to_obtain [clear_hand] when [stuck_hand] do [revise(clear_hand)]).",
                   test, 0, Ids, none).
remove(Ids) :- forall(member(Id, Ids), remove_rules(Id)).

test(precondition_becomes_a_goal, [setup((setup, chain_rules(Ids))), cleanup((cleanup, remove(Ids)))]) :-
    % close_hand needs clear_hand: opening the hand on the part it holds gives it
    plan([object_held], [arm = pickup, stuck_hand, object_held, hand_opening = 0.03],
         Rule, Steps, Proof),
    Rule == t_close,
    Steps == [open_hand(0.08), close_hand(0.05)],
    Proof.subgoals = [Sub],
    Sub.rule == t_open,
    Sub.goal == "clear_hand".
test(a_revision_against_the_sensors_establishes_nothing,
     [setup((setup, chain_rules(Ids))), cleanup((cleanup, remove(Ids))), fail]) :-
    % opening an empty hand does not make it clear by its postcondition (nothing
    % was held), and t_free would only say so, against what the sensors read
    plan([object_held], [arm = pickup, stuck_hand, hand_opening = 0.03], _, _, _).
test(why_a_revision_against_the_sensors_is_not_planned,
     [setup((setup, chain_rules(Ids))), cleanup((cleanup, remove(Ids)))]) :-
    why_not(r_rec, [clear_hand], [arm = pickup, stuck_hand], [], Reasons),
    member(R, Reasons), R.rule == t_free,
    sub_string(R.reason, _, _, _, "which the sensors decide and do not bear out"), !.
test(a_subgoal_needs_actions_that_establish_it,
     [setup((setup, add_rules_text("recovery_rule(t_grip, to_obtain [object_held] when [] do [close_hand(0.05)]).
                                    recovery_rule(t_nothing, to_obtain [clear_hand] when [] do []).", test, 0, Ids, none))),
      cleanup((cleanup, remove(Ids))), fail]) :-
    plan([object_held], [arm = pickup, hand_opening = 0.03], _, _, _).
test(facts_the_sensors_do_not_decide_hold_only_when_there, [setup(setup), cleanup(cleanup)]) :-
    \+ goal_holds(r_rec, [arm = park], lamp_on),
    \+ goal_holds(r_rec, [object_picked_up_at = elsewhere], object_picked_up_at = park),
    goal_holds(r_rec, [object_picked_up_at = park], object_picked_up_at = park).
test(a_compound_action_inside_itself_ends,
     [setup((setup, add_rules_text("compound_action(t_forever(F), [t_forever(F)]).
                                    recovery_rule(t_forever, to_obtain [arm = F] when [] do [t_forever(F)]).", test, 0, Ids, none))),
      cleanup((cleanup, remove(Ids))), fail]) :-
    plan([arm = place], [arm = xyz(0.5, 0.25, 0.036)], t_forever, _, _).
test(plan_steps_are_counted_while_planning,
     [setup((setup, add_rules_text("compound_action(t_wide(F), [move(F), move(F), move(F), move(F), move(F), move(F), move(F), move(F), move(F), move(F), move(F), move(F), move(F), move(F), move(F)]).
                                    compound_action(t_wider(F), [t_wide(F), t_wide(F), t_wide(F)]).
                                    recovery_rule(t_wider, to_obtain [arm = F] when [] do [t_wider(F)]).", test, 0, Ids, none))),
      cleanup((cleanup, remove(Ids)))]) :-
    % 45 steps is over max_plan_steps (40): the next rule plans instead
    plan([arm = place], [arm = xyz(0.5, 0.25, 0.036), clear_hand], Rule, _, _),
    Rule == arm_large_error.
test(loop_check, [setup((setup, add_rules_text("recovery_rule(t_loop, to_obtain [clear_hand] when [] do [close_hand(0.05)]).", test, 0, Ids, none))), cleanup((cleanup, remove(Ids))), fail]) :-
    plan([clear_hand], [arm = park, object_held], _, _, _).
test(goal_holds_within_tolerance, [setup(setup), cleanup(cleanup)]) :-
    goal_holds(r_rec, [hand_opening = 0.0512], hand_opening = 0.05),
    goal_holds(r_rec, [clear_hand], not object_held),
    \+ goal_holds(r_rec, [hand_opening = 0.04], hand_opening = 0.05).

% Parts the program put down.
test(a_part_seen_off_its_place_is_put_there_again, [setup(setup), cleanup(cleanup)]) :-
    plan([not part_misplaced(cube1)],
         [arm = place, clear_hand, hand_opening = 0.08, part_placed(cube1, place),
          part_misplaced(cube1), part_seen(cube1, xyz(0.48, 0.25, 0.035))], Rule, Steps, _),
    Rule == place_again,
    memberchk(move_directly(xyz(0.48, 0.25, 0.035)), Steps),
    last(Steps, move_directly(Above)), Above = xyz(0.45, 0.25, _),
    memberchk(move_directly(place), Steps).
test(a_part_gone_is_replaced_by_the_next_one, [setup(setup), cleanup(cleanup)]) :-
    plan([not part_misplaced(cube1)],
         [arm = place, clear_hand, hand_opening = 0.08, part_placed(cube1, place),
          part_misplaced(cube1), part_seen(cube2, xyz(0.55, -0.2, 0.025))], Rule, Steps, _),
    Rule == place_next,
    Steps = [forget(part_placed(cube1, place))|_],
    memberchk(move_directly(xyz(0.55, -0.2, 0.025)), Steps),
    memberchk(move_directly(place), Steps).

test(a_fixture_a_part_lies_on_is_not_a_free_place, [setup(setup), cleanup(cleanup)]) :-
    % cube1 fell over on its fixture (not seen standing): another part put there
    % would land on it
    why_not(r_rec, [not part_misplaced(cube1)],
            [arm = place, clear_hand, hand_opening = 0.08, part_placed(cube1, place),
             part_misplaced(cube1), part_lying(cube1, xyz(0.4604, 0.25, 0.03)),
             part_seen(cube2, xyz(0.55, -0.2, 0.025))], [], Reasons),
    \+ plan([not part_misplaced(cube1)],
            [arm = place, clear_hand, hand_opening = 0.08, part_placed(cube1, place),
             part_misplaced(cube1), part_lying(cube1, xyz(0.4604, 0.25, 0.03)),
             part_seen(cube2, xyz(0.55, -0.2, 0.025))], place_next, _, _),
    member(R, Reasons), R.rule == place_next,
    sub_string(R.reason, _, _, _, "no part is at place already"), !.
test(a_part_grasped_again_is_grasped_at_its_measured_size, [setup(setup), cleanup(cleanup)]) :-
    % cube1 measured 0.0567 in the hand (part_size_varies): the hand closes to that
    plan([not part_misplaced(cube1)],
         [arm = place, clear_hand, hand_opening = 0.08, part_placed(cube1, place),
          part_measured(cube1, 0.0567), part_misplaced(cube1),
          part_seen(cube1, xyz(0.48, 0.25, 0.035))], Rule, Steps, _),
    Rule == place_again,
    memberchk(close_hand(0.0567), Steps).

test(no_step_wider_than_the_hand_is_planned, [setup(setup), cleanup(cleanup)]) :-
    % something pushed the fingers apart past the hand's largest opening: hand_too_closed
    % would open the hand to it, a command the robot refuses
    \+ plan([hand_opening = 0.1147], [arm = pickup, clear_hand, hand_opening = 0.0798], _, _, _).

:- end_tests(kb_recovery).
