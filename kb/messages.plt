:- begin_tests(kb_messages).
:- use_module(messages).
:- use_module(rulebase, [add_rules_text/3]).

raised(Text, E) :-
    catch(( add_rules_text(Text, t_messages, _), E = none ), E0, E = E0).

test(a_clash_carries_its_culprit_as_a_term) :-
    raised("recovery_rule(regrasp_next, to_obtain [x] when [] do []).", E),
    E == error(permission_error(add, rule, named(recovery_rule, regrasp_next)),
               clash(name_taken(builtin))),
    error_text(E, "a recovery_rule named regrasp_next already exists (built in)"),
    error_kind(E, clash).
test(print_message_says_what_error_text_says) :-
    E = error(permission_error(add, rule, tolerance(t_attr)), clash(two_tolerances(s1, s2))),
    error_text(E, Text),
    Text == "attribute t_attr has two tolerances, s1 and s2",
    message_to_string(E, Printed),
    Printed == Text.
test(swi_prolog_says_its_own_errors_its_own_way) :-
    E = error(syntax_error(operator_expected), string("a b", 1)),
    error_text(E, "column 2: syntax error: operator expected"),
    message_to_string(E, Printed),
    Printed \== "column 2: syntax error: operator expected".
test(a_long_name_is_cut_with_the_sentence) :-
    length(Cs, 500), maplist(=(0'n), Cs), atom_codes(Name, Cs),
    error_text(error(permission_error(add, rule, named(sensor_rule, Name)),
                     clash(name_taken(builtin))), Text),
    string_length(Text, 369),
    sub_string(Text, _, 3, 0, "...").
test(a_reserved_term_is_the_culprit) :-
    raised("knowing_that(t_reserved(X)) :- X = '$v'(1, 2).", E),
    E = error(domain_error(rule_without_reserved_terms, '$v'(1, 2)), reserved(written)),
    error_text(E, "'$v'/N stands for a sensor's number inside the monitor (kb/watch.pl): no rule may write it").
test(a_code_no_text_can_hold_is_the_culprit) :-
    catch(kb_vocabulary:bounded_text(atom_codes, [_, [97, 0]]), E, true),
    E == error(domain_error(representable_code, 0), text_made),
    error_text(E, "code 0 (U+0000) cannot be written as text (NUL, or half of a UTF-16 pair): no text may hold it").

:- end_tests(kb_messages).
