:- begin_tests(kb_ops).
:- use_module(ops).

test(recovery_rule_form) :-
    term_string(T, "to_obtain [object_held] when [clear_hand] do [open_hand(0.08)]",
                [module(kb_ops)]),
    T = to_obtain(when([object_held], do([clear_hand], [open_hand(0.08)]))).
test(sensor_rule_form) :-
    term_string(T, "if [not finger_touch(left)] then clear_hand", [module(kb_ops)]),
    T = if(then([not(finger_touch(left))], clear_hand)).
test(conditional_postcondition_form) :-
    term_string(T, "if sensed(object_held) then [add(x)] else [del(x)]", [module(kb_ops)]),
    T = if(then(sensed(object_held), else([add(x)], [del(x)]))).
test(fits_in_an_argument) :-
    term_string(T, "recovery_rule(r, to_obtain [a] when [b] do [c])", [module(kb_ops)]),
    T = recovery_rule(r, _).

:- end_tests(kb_ops).
