:- begin_tests(kb_rulebase).
:- use_module(rulebase).
:- use_module(ops, [op(_, _, _)]).

test(adds_a_recovery_rule_keeping_variable_names, [cleanup(remove_rules(Id))]) :-
    add_rules_text("recovery_rule(test_wait, to_obtain [arm = F] when [] do [move(F)]).",
                   test, [Id], Error),
    Error == none,
    rule_record(Id, recovery_rule, test_wait, test, _),
    kb_rules:recovery_rule(test_wait, to_obtain [arm = X] when [] do [move(Y)], VNs),
    X == Y,
    memberchk('F' = V, VNs), V == X.
test(removes_a_rule) :-
    add_rules_text("knowing_that(test_fact(1)).", test, [Id], none),
    kb_rules:knowing_that(test_fact(1)),
    remove_rules(Id),
    \+ kb_rules:knowing_that(test_fact(1)),
    \+ rule_record(Id, _, _, _, _).
test(syntax_error_names_line_and_column) :-
    add_rules_text("knowing_that(a).\nknowing_that(b c).", test, Ids, Error),
    Ids == [],
    Error = error(syntax, Message),
    contains(Message, "line 2, column 16: syntax error: operator expected"),
    \+ kb_rules:knowing_that(a).
test(all_or_nothing) :-
    add_rules_text("knowing_that(test_ok). not_a_kind(x).", test, Ids, Error),
    Ids == [],
    Error = error(invalid, Message),
    contains(Message, "not_a_kind"),
    \+ kb_rules:knowing_that(test_ok).
test(bad_shape_is_refused) :-
    add_rules_text("recovery_rule(r, to_obtain object_held when [] do []).", test, [], Error),
    Error \== none.
test(kinds) :-
    rule_kind((knowing_that(x) :- true), knowing_that),
    rule_kind(post(move(_), []), postcondition),
    \+ rule_kind(foo(1), _).

contains(S, Sub) :- once(sub_string(S, _, _, _, Sub)).

:- end_tests(kb_rulebase).
