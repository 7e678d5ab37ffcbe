:- begin_tests(kb_discovery).
:- use_module(discovery).
:- use_module(world).
:- use_module(ops, [op(_, _, _)]).

setup :-
    declare_world(r_disc, [ frame(park, xyz(0.3, 0, 0.4)), part(cube, 0.05),
                            feeder(pickup, cube, xyz(0.45, -0.2, 0.025), xyz(0.1, 0, 0), 3),
                            frame(place, xyz(0.45, 0.25, 0.036)) ]).
cleanup :- forget_world(r_disc).

% The hand was to open on the fixture, and closed further instead (it still
% holds the part): what the knowledge proposes.
halted_holding([arm = place, hand_opening = 0.0509, fingers_stalled, touch_sensor_triggered,
                object_held, part_placed(cube1, place)]).

texts(Goal, Texts) :-
    halted_holding(M),
    findall(K-T, ( kb_discovery:candidate(r_disc, [Goal], M, C), K = C.kind, T = C.text ), Texts).

test(regression_finds_the_instruction_that_makes_the_goal, [setup(setup), cleanup(cleanup)]) :-
    texts(hand_opening = 0.08, Texts),
    memberchk(regression-T, Texts),
    sub_string(T, _, _, _, "to_obtain [hand_opening=A] when [fingers_stalled, object_held, touch_sensor_triggered] do [open_hand(A)]"), !.
test(a_rule_that_did_not_apply_is_proposed_with_what_held_instead, [setup(setup), cleanup(cleanup)]) :-
    % hand_too_closed needs an empty hand; the hand holds the part
    texts(hand_opening = 0.08, Texts),
    memberchk(relaxed-T, Texts),
    sub_string(T, _, _, _, "when [object_held, hand_opening=B, B<A] do [open_hand(A)]"), !.
test(an_argument_the_goal_leaves_open_is_bounded_by_its_setting, [setup(setup), cleanup(cleanup)]) :-
    texts(clear_hand, Texts),
    memberchk(regression-T, Texts),
    sub_string(T, _, _, _, "A is max_hand_opening] do [open_hand(A)]"), !.
test(a_stop_says_what_held_in_words, [setup(setup), cleanup(cleanup)]) :-
    texts(clear_hand, Texts),
    memberchk(stop-T, Texts),
    sub_string(T, _, _, _, "the hand holds a part"), !.
test(goals_are_general, [setup(setup), cleanup(cleanup)]) :-
    texts(not part_misplaced(cube1), Texts),
    forall(member(_-T, Texts), \+ sub_string(T, _, _, _, "cube1")).

test(a_goal_that_holds_needs_no_rule, [setup(setup), cleanup(cleanup)]) :-
    % the hand holds a part: object_held is no goal, whatever the halt said
    texts(object_held, Texts),
    Texts == [].

:- end_tests(kb_discovery).
