:- begin_tests(kb_settings).
:- use_module(settings).
:- use_module(library(settings), [list_settings/1]).

test(known_setting, [true(V =:= 0.004)]) :-
    kb_setting(arm_position_tolerance, V).
test(limits_are_whole_numbers) :-
    forall(member(N, [max_recovery_depth, max_recovery_attempts, max_recoveries_per_run, max_plan_steps]),
           ( kb_setting(N, V), integer(V), V > 0 )).
test(unknown_setting, [throws(error(existence_error(setting, _), _))]) :-
    kb_setting(no_such_thing, _).

:- end_tests(kb_settings).
