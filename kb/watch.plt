:- begin_tests(kb_watch).
:- use_module(reprise).
:- use_module(rulebase, [add_rules_text/5, remove_origin/3]).

decls([_{line: 0, kind: "robot", name: "a_robot", quantities: _{max_hand_opening: 0.08}},
       _{line: 1, kind: "frame", name: "park", at: [0.3, 0.0, 0.4]},
       _{line: 2, kind: "part", name: "cube", size: 0.05},
       _{line: 3, kind: "feeder", name: "pickup", part: "cube", at: [0.45, -0.2, 0.025],
         pitch: [0.1, 0, 0], count: 3}]).
instrs([_{line: 4, name: "close_hand", args: [0.05]},
        _{line: 5, name: "move", args: ["park"]},
        _{line: 6, name: "open_hand", args: [0.08]}]).

readings(Touch, W, Arm, _{touching: Touch, gripper_width: W, gripper_target: 0.04,
                          arm_position: Arm, parts: []}).

% The run holds the part at the pickup, about to carry it (instruction 2).
holding(Run) :-
    init_kb, decls(D), instrs(I),
    readings([], 0.08, [0.45, -0.2, 0.025], R0),
    start_run(Run, D, I, R0, _),
    expect(Run, program, 1, _),
    readings([left, right], 0.0509, [0.45, -0.2, 0.025], R1),
    observe(Run, program, 1, after, R1, O), O.missing == [], O.unexpected == [].

test(carrying_is_watched_through_four_comparisons_of_the_gripper_width,
     [setup(holding(w_carry)), cleanup(end_run(w_carry))]) :-
    expect(w_carry, program, 2, E),
    E.watch == [arm_position, gripper_target, gripper_width, parts, touching],
    look(w_carry, _{touching: ["left", "right"], gripper_width: 0.05, gripper_target: 0.04,
                    arm_position: [0.45, -0.2, 0.1], parts: []}, L),
    L.verdict == 0,
    L.guards.touching == ["left", "right"],
    L.guards.guards == [[<, [r, gripper_width], 0.077, 1],
                        [>, [-, [r, gripper_target], [r, gripper_width]], 0.025, 0],
                        [>, [-, [r, gripper_width], [r, gripper_target]], 0.025, 0],
                        [>, [r, gripper_width], [+, [r, gripper_target], 0.003], 1]].

test(a_lost_part_is_no_guard_but_a_verdict,
     [setup(holding(w_lost)), cleanup(end_run(w_lost))]) :-
    expect(w_lost, program, 2, _),
    look(w_lost, _{touching: [], gripper_width: 0.041, gripper_target: 0.04}, L),
    L.verdict == 1, L.guards == none.

test(the_arm_off_every_frame_has_no_guards,
     [setup(holding(w_off)), cleanup(end_run(w_off))]) :-
    % the hand opens with the arm off every frame: the watched arm = xyz(..) holds
    % the sensor's numbers (rounded), which no guard can follow
    expect(w_off, program, 2, _),
    readings([left, right], 0.0509, [0.3, 0.1, 0.3], R),
    observe(w_off, program, 2, after, R, _),
    expect(w_off, program, 3, E),
    E.watch == [arm_position],
    look(w_off, _{arm_position: [0.3, 0.1, 0.3]}, L),
    L.verdict == 0, L.guards == none.

test(a_reading_unified_with_a_constant_has_no_guards,
     [setup(holding(w_const)), cleanup(( end_run(w_const), remove_origin(w_const, 0, _) ))]) :-
    % whether 0.05 = W depends on W itself, not on a comparison of it
    add_rules_text("sensor_rule(w_exact, if [gripper_width(0.05)] then object_held).",
                   w_const, 0, _, none),
    expect(w_const, program, 2, E),
    E.watch == [arm_position, gripper_target, gripper_width, parts, touching],
    look(w_const, _{touching: ["left", "right"], gripper_width: 0.05, gripper_target: 0.04,
                    arm_position: [0.45, -0.2, 0.1], parts: []}, L),
    L.verdict == 0, L.guards == none.

% kb_watch follows the rules clause by clause as kb_models:condition/1 and
% kb_world:value/2 evaluate them: every clause of those has one here with a
% head of its shape (a first argument of the same name and arity, or a
% variable), so that a clause added to one and not the other fails this.
test(every_condition_and_value_clause_has_its_follower) :-
    Pairs = [follows(kb_models:condition(_), kb_watch:condition(_)),
             follows(kb_world:value(_, _), kb_watch:value(_, _))],
    forall(member(follows(Evaluator, Follower), Pairs),
           ( head_shapes(Evaluator, Evaluated),
             assertion(Evaluated \== []),
             head_shapes(Follower, Followed),
             msort(Evaluated, E), msort(Followed, F),
             assertion(ord_subtract_bag(E, F, [])) )).

head_shapes(M:Head, Shapes) :-
    findall(Shape, ( clause(M:Head, _), arg(1, Head, A), shape(A, Shape) ), Shapes).

shape(A, var) :- var(A), !.
shape(A, N/Ar) :- functor(A, N, Ar).

% What of the first bag is not in the second, counted.
ord_subtract_bag([], _, []).
ord_subtract_bag([X|Xs], Ys, Left) :-
    (   selectchk(X, Ys, Ys1) -> ord_subtract_bag(Xs, Ys1, Left)
    ;   Left = [X|Left1], ord_subtract_bag(Xs, Ys, Left1)
    ).

:- end_tests(kb_watch).
