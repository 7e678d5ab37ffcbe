:- begin_tests(kb_rules).
:- use_module(rules).
:- use_module(ops, [op(_, _, _)]).

% The default knowledge base is whole: every instruction has a
% precondition, a postcondition and a way to be done, and every recovery
% action is something the planner knows.

test(every_instruction_has_semantics) :-
    forall(kb_rules:instruction(I, syntax(_)),
           ( clause(kb_rules:prec(I, _), _),
             clause(kb_rules:post(I, _), _),
             ( clause(kb_rules:robot_command(I, _), _) ; clause(kb_rules:compound_action(I, _), _) ) )).
test(every_recovery_action_is_known) :-
    forall(( kb_rules:recovery_rule(_, to_obtain _ when _ do Actions, _), member(A, Actions) ),
           known_action(A)).
test(the_papers_rules_are_there, [set(N == [arm_large_error, arm_small_error, hand_too_closed, regrasp_next])]) :-
    member(N, [regrasp_next, arm_small_error, arm_large_error, hand_too_closed]),
    kb_rules:recovery_rule(N, _, _).
test(sensed_attributes_have_sensor_rules) :-
    forall(kb_rules:sensed_attribute(A),
           ( kb_rules:sensor_rule(_, if _ then C, _), ( C = (A = _) ; functor(C, A, _) ) -> true )).

known_action(compute(_)) :- !.
known_action(revise(_)) :- !.
known_action(forget(_)) :- !.
known_action(A) :- clause(kb_rules:compound_action(A, _), _), !.
known_action(A) :- kb_rules:instruction(I, _), \+ A \= I, !.

:- end_tests(kb_rules).
